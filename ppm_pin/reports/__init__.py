"""Report writers: with the CLI and the viewer, the only modules that write files."""
