"""numpy kernels that write every intermediate into preallocated buffers (``out=`` ufunc calls).

The plain numpy kernels of :mod:`ppm_pin.paper.symbolic.numeric` evaluate each assignment as a
numpy expression: every operation allocates a fresh temporary and runs its own pass over
memory. For the batched closed forms (a few dozen flops per state) that allocation and the
extra passes cost as much as the arithmetic. Here each CSE'd assignment is compiled into a
sequence of ufunc calls with the output argument into a small pool of scratch buffers (one
block of states each), reused as soon as a value is dead, and the outputs are written straight
into the caller's result columns:

* ``a - b`` (an ``Add`` with a negated term) becomes ``subtract``, ``a / b`` ``divide``, ``-a`` ``negative``,
  ``x**2`` ``multiply(x, x)``, ``x**-1`` ``divide(1.0, x)``, ``x**-2`` ``divide(1.0, x*x)``,
  ``x**(1/2)`` ``sqrt``; a numeric factor is applied last; other powers go to ``power``;
* a product of squares is squared once: ``a**2 b**2`` is ``(a b)**2`` (one pass fewer per
  extra square);
* an assigned value that is itself an output and feeds no later assignment is computed
  straight into its output column (no copy);
* numbers are named 0-d float64 arrays bound once (``_<name>_k<i>``): a Python float operand
  costs numpy a scalar conversion on every call (~0.5 us, a third of a ufunc call on a block);
* the output buffer is passed positionally (numpy parses a keyword ``out=`` more slowly);
* an expression is evaluated operand by operand, so at most a handful of buffers are live.

:func:`_inplace_source` returns the source of ``name(out, scratch, *args)`` (preceded by the
constants' definitions, which use ``array``) and the number of scratch buffers it needs. The
arithmetic is that of the expressions; products may associate differently (a few ulp).
"""

from __future__ import annotations

import math

import sympy as sp

__all__: list[str] = []

_FUNCS = {sp.sin: "sin", sp.cos: "cos", sp.acos: "arccos", sp.sqrt: "sqrt", sp.exp: "exp", sp.log: "log"}


class _Emitter:
    """Turns sympy expressions into ``out=`` ufunc calls over named buffers ``t[i]``."""

    def __init__(self, names: dict, prefix: str = "") -> None:
        self.names = dict(names)  # symbol -> Python name of an input or a live buffer
        self.prefix = prefix
        self.constants: dict[float, str] = {}  # value -> name of its 0-d array
        self.lines: list[str] = []
        self.free: list[str] = []
        self.n_buffers = 0
        self.owned: set[str] = set()  # buffer names (recyclable)

    def buffer(self) -> str:
        if self.free:
            return self.free.pop()
        name = f"t[{self.n_buffers}]"
        self.n_buffers += 1
        self.owned.add(name)
        return name

    def release(self, name: str) -> None:
        if name in self.owned and name not in self.free and name not in self.names.values():
            self.free.append(name)

    def const(self, value) -> str:
        """The name of the 0-d array holding ``float(value)``."""
        v = float(value)
        if v not in self.constants:
            self.constants[v] = f"_{self.prefix}k{len(self.constants)}"
        return self.constants[v]

    def call(self, func: str, args: list[str], out: str | None) -> str:
        target = out or self.buffer()
        self.lines.append(f"    {func}({', '.join(args)}, {target})")
        return target

    def operand(self, expr) -> tuple[str, bool]:
        """``(text, is_scalar)``: a number as a literal, a symbol by name, else evaluated into a buffer."""
        if expr.is_Number:
            return self.const(expr), True
        if expr.is_Symbol:
            return self.names[expr], False
        return self.value(expr, None), False

    def value(self, expr, out: str | None) -> str:
        """Evaluate ``expr`` into ``out`` (or a new buffer); returns the name holding it."""
        if expr.is_Symbol or expr.is_Number:
            text, scalar = self.operand(expr)
            if out is None and not scalar:
                return text
            return self.call("multiply", [text, self.const(1.0)], out)
        if expr.is_Add:
            return self._add(expr, out)
        if expr.is_Mul:
            return self._mul(expr, out)
        if expr.is_Pow:
            return self._pow(expr, out)
        func = _FUNCS.get(expr.func)
        if func is not None and len(expr.args) == 1:
            text, _ = self.operand(expr.args[0])
            self.release(text)
            return self.call(func, [text], out)
        raise NotImplementedError(f"no in-place form for {expr.func.__name__}")  # pragma: no cover

    def _split_negative(self, term):
        """``(True, -term)`` for a term with a negative numeric factor, else ``(False, term)``."""
        coeff, rest = term.as_coeff_Mul()
        if coeff.is_Number and coeff < 0:
            return True, (-coeff) * rest
        return False, term

    def _add(self, expr, out):
        terms = list(expr.args)
        # a positive, non-number first term, if any: the others are added or subtracted
        terms.sort(key=lambda t: (self._split_negative(t)[0], t.is_Number))
        neg0, first = self._split_negative(terms[0])
        text, scalar = self.operand(first)
        acc = None
        if scalar:
            acc_text = text
        else:
            acc_text = text
        for term in terms[1:]:
            neg, mag = self._split_negative(term)
            other, _ = self.operand(mag)
            func = "subtract" if neg else "add"
            if acc is None:
                if neg0:  # -first + ... : start with the negation
                    self.release(acc_text)  # (released first: a dead temporary is written over)
                    acc = self.call("negative", [acc_text], out if out not in (other,) else None)
                    acc_text = acc
                    neg0 = False
                    acc = self.call(func, [acc_text, other], acc)
                else:
                    self.release(acc_text)
                    acc = self.call(func, [acc_text, other], self._target(out, other))
            else:
                acc = self.call(func, [acc, other], acc)
            self.release(other)
        if acc is None:  # a single term (not produced by sympy, kept for safety)
            acc = self.call("negative" if neg0 else "positive", [acc_text], out)
        return self._into(acc, out)

    def _mul(self, expr, out):
        coeff, rest = expr.as_coeff_Mul()
        factors = list(sp.Mul.make_args(rest))
        divisors = [f.args[0] for f in factors if f.is_Pow and f.args[1] == -1]
        factors = [f for f in factors if not (f.is_Pow and f.args[1] == -1)]
        if not factors:  # coeff / (a b ...)
            factors, divisors, coeff = [sp.Float(float(coeff))], divisors, sp.Integer(1)
        if coeff == -1 and len(factors) == 1 and not divisors:
            text, _ = self.operand(factors[0])
            self.release(text)
            return self.call("negative", [text], out)
        squares = [f.args[0] for f in factors if f.is_Pow and f.args[1] == 2]
        if len(squares) > 1:  # a**2 b**2 = (a b)**2: one squaring pass for all of them
            factors = [f for f in factors if not (f.is_Pow and f.args[1] == 2)]
            factors.insert(0, sp.Pow(sp.Mul(*squares, evaluate=False), 2, evaluate=False))
        acc = None
        acc_text, _ = self.operand(factors[0])
        for f in factors[1:]:
            other, _ = self.operand(f)
            if acc is None:
                self.release(acc_text)
                acc = self.call("multiply", [acc_text, other], self._target(out, other))
            else:
                acc = self.call("multiply", [acc, other], acc)
            self.release(other)
        if coeff != 1:
            if acc is None:
                self.release(acc_text)
                acc = self.call("multiply", [acc_text, self.const(coeff)], self._target(out, acc_text))
            else:
                acc = self.call("multiply", [acc, self.const(coeff)], acc)
        for d in divisors:  # a / b as one division, not a reciprocal and a product
            other, _ = self.operand(d)
            if acc is None:
                self.release(acc_text)
                acc = self.call("divide", [acc_text, other], self._target(out, other))
            else:
                acc = self.call("divide", [acc, other], acc)
            self.release(other)
        if acc is None:
            return self.value(factors[0], out) if out is not None else acc_text
        return self._into(acc, out)

    def _pow(self, expr, out):
        base, exp = expr.args
        text, _ = self.operand(base)
        if exp != 3:  # one read per element: the result may overwrite a dead temporary operand
            self.release(text)
        if exp == 2:
            r = self.call("multiply", [text, text], self._target(out, text))
        elif exp == -1:
            r = self.call("divide", [self.const(1.0), text], self._target(out, text))
        elif exp == -2:
            r = self.call("multiply", [text, text], self._target(out, text))
            r = self.call("divide", [self.const(1.0), r], r)
        elif exp == sp.Rational(1, 2):
            r = self.call("sqrt", [text], self._target(out, text))
        elif exp == 3:
            r = self.call("multiply", [text, text], self._target(out, text))
            r = self.call("multiply", [r, text], r)
        else:
            r = self.call("power", [text, self.const(exp)], self._target(out, text))
        if exp == 3:
            self.release(text)
        return self._into(r, out)

    def _target(self, out, reads: str):
        """A buffer to write a result into: ``out`` unless the operation still reads it."""
        return out if out is not None and out != reads else None

    def _into(self, name: str, out):
        if out is None or name == out:
            return name
        self.lines.append(f"    {out}[...] = {name}")
        self.release(name)
        return out


def _inplace_source(name: str, args, program: list, outputs: list) -> tuple[str, int]:
    """Source of ``name(out, t, *args)`` evaluating ``program`` then ``outputs`` with ``out=`` calls.

    Args:
        name: Function name.
        args: Input symbols (each a 1-D float64 array of one block, read only).
        program: ``[(symbol, expression)]`` assignments, in order (the CSE'd stages).
        outputs: Output expressions; output ``i`` is written into ``out[i]`` (a 1-D array view).

    Returns:
        ``(source, n_buffers)``: the source defines the kernel's constants (with ``array``) and
        the kernel; the caller passes ``t``, a list of at least ``n_buffers`` scratch arrays of
        the block's length.
    """
    names = {a: str(a) for a in args}
    em = _Emitter(names, prefix=f"{name}_")
    outputs = [sp.sympify(e) for e in outputs]
    # last use of each assigned symbol, so its buffer is recycled after it
    uses: dict = {}
    for i, (_, expr) in enumerate(program):
        for s in expr.free_symbols:
            uses[s] = i
    read_by_program = set(uses)
    for s in set().union(*(e.free_symbols for e in outputs)) if outputs else ():
        uses[s] = len(program)
    # an assignment that is an output and feeds no other assignment goes straight into its column
    direct: dict = {}
    for k, expr in enumerate(outputs):
        if expr.is_Symbol and expr not in names and expr not in read_by_program and expr not in direct:
            direct[expr] = f"out[{k}]"
    for i, (sym, expr) in enumerate(program):
        if sym not in uses:
            continue  # dead
        target = direct.get(sym) or em.buffer()
        em.names[sym] = target
        em.value(expr, target)
        for s in expr.free_symbols:
            if uses.get(s) == i and s in em.names and s not in names:
                buf = em.names.pop(s)
                em.release(buf)
    for k, expr in enumerate(outputs):
        if expr.is_Number:
            em.lines.append(f"    out[{k}][...] = {float(expr)!r}")
        elif expr.is_Symbol:
            if em.names[expr] != f"out[{k}]":
                em.lines.append(f"    out[{k}][...] = {em.names[expr]}")
        else:
            em.value(expr, f"out[{k}]")
    header = f"def {name}(out, t, {', '.join(str(a) for a in args)}):"
    constants = [
        f"{n} = array({v!r})" if math.isfinite(v) else f"{n} = array(float({str(v)!r}))"
        for v, n in em.constants.items()
    ]
    return "\n".join([*constants, header, *em.lines, "    return None"]), em.n_buffers
