"""The paper's report writers: the experiment of Section V (Tables II/III, the findings), the Table II
identification, the Monte-Carlo study and the validation of its closed forms.

With the CLI, the engine's :mod:`ppm_pin.reports` and the viewers, the only modules that write files.
"""
