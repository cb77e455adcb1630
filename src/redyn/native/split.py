"""One large CasADi-generated C function split into translation units compiled in parallel.

A C compiler's time grows faster than linearly with the length of one function (its
register allocation and scheduling see the whole body), and one translation unit uses one
core. ``split_source(text, pieces)`` cuts the largest ``casadi_f<k>`` of a
``native.cache.c_source`` text, a straight-line sequence of assignments to locals
``a<k>``, into ``pieces`` consecutive runs of statements, each a function of its own
translation unit: the locals live across a cut (found by a backward liveness scan) are
stored into a scratch array at the end of one run and read from it where the next runs
use them.
Every operation is the same, in the same order, on the same IEEE doubles: the results are
bit-identical to the unsplit function's.

Returns [main text, part texts...]: the main text defines the original function (calling
the parts in turn) and everything else of ``text``; each part text holds the helpers and
constants it needs (as statics). A text that is not of that form (other locals, control
flow, no function long enough) comes back unchanged as one text.
"""

from __future__ import annotations

import re

#: Statements of a function below which it is not split (compiles in well under a second).
MIN_STATEMENTS = 4000
#: Statements per piece aimed at by ``pieces_for``.
STATEMENTS_PER_PIECE = 2500
MAX_PIECES = 12

_HEAD = re.compile(r"^static int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
                   r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n", re.M)
_DECL = re.compile(r"^  casadi_real (a\d+(?:, a\d+)*);$")
_LOCAL = re.compile(r"\ba\d+\b")
_WRITE = re.compile(r"^\s*(a\d+)\s*=(?!=)")
#: The statements of CasADi's straight-line code: an assignment to a local, to a result,
#: to the work array or to a call's argument pointers, or a call of a helper function.
_STATEMENT = re.compile(r"^  (?:a\d+ ?=[^;{}]*|if \(res\[\d+\]!=0\) res\[\d+\]\[\d+\]=a\d+"
                        r"|w\[\d+\] ?= ?[^;{}]*|(?:arg|res)\[\d+\]=[^;{}]*"
                        r"|if \(casadi_f\d+\([^;{}]*\)\) return \d+);$")
_API = ('#if defined(__GNUC__)\n#define REDYN_PART __attribute__((visibility("hidden")))\n'
        "#else\n#define REDYN_PART\n#endif\n")
_PREFIX = re.compile(r"^ *#define CASADI_PREFIX\(ID\) (\w+_) ## ID$", re.M)
_SIGNATURE = ("(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, "
              "casadi_real* s)")


def pieces_for(text: str) -> int:
    """How many pieces ``split_source`` should cut ``text``'s largest function into."""
    body = _largest(text)
    if body is None:
        return 1
    n = len(body[3])
    return 1 if n < MIN_STATEMENTS else max(2, min(MAX_PIECES, round(n / STATEMENTS_PER_PIECE)))


def _largest(text: str):
    """(name, start, end, statements) of the longest straight-line casadi_f<k>, or None."""
    best = None
    for m in _HEAD.finditer(text):
        end = text.find("\n}\n", m.end())
        if end < 0:
            continue
        lines = text[m.end():end].split("\n")
        if best is None or len(lines) > len(best[3]):
            best = (m.group(1), m.start(), end + 3, lines)
    if best is None:
        return None
    statements = []
    for line in best[3]:
        if _DECL.match(line) or line.strip() == "return 0;":
            continue
        if not _STATEMENT.match(line):
            return None          # not straight-line code of simple statements
        statements.append(line)
    return best[0], best[1], best[2], statements


def _uses(line: str) -> tuple[set, str | None]:
    """(locals read, local written or None) of one statement."""
    w = _WRITE.match(line)
    rest = line[w.end():] if w else line
    return set(_LOCAL.findall(rest)), (w.group(1) if w else None)


def split_source(text: str, pieces: int, name: str) -> list[str]:
    """[main text, part texts...] of ``text`` with its largest function cut into
    ``pieces`` (module docstring); ``name``: a C identifier unique to this library, the
    prefix of the parts' functions. ``[text]`` when it cannot or need not be split."""
    found = _largest(text) if pieces > 1 else None
    if found is None or len(found[3]) < 2 * pieces:
        return [text]
    fname, start, end, statements = found
    prefix = _PREFIX.search(text[:start])
    if prefix is None:
        return [text]
    uses = [_uses(s) for s in statements]
    # live[i]: the locals read at or after statement i before being written there.
    n, live, sizes = len(statements), set(), [0] * len(statements)
    for i in range(n - 1, -1, -1):
        reads, write = uses[i]
        if write is not None:
            live.discard(write)
        live |= reads
        sizes[i] = len(live)
    # Each cut where the fewest locals cross it, within a window about its even place.
    window = n // (4 * pieces)
    bounds = [0] + [min(range(c - window, c + window + 1), key=lambda i: (sizes[i], abs(i - c)))
                    for c in (round(k * n / pieces) for k in range(1, pieces))] + [n]
    live_at, live, cuts = {}, set(), set(bounds[1:-1])
    for i in range(n - 1, -1, -1):
        reads, write = uses[i]
        if write is not None:
            live.discard(write)
        live |= reads
        if i in cuts:
            live_at[i] = set(live)
    slots = {v: k for k, v in enumerate(sorted({v for s in live_at.values() for v in s}))}
    preamble, rest = text[:start], text[end:]
    part_texts, calls = [], []
    for k in range(pieces):
        lo, hi = bounds[k], bounds[k + 1]
        # A value from an earlier piece is read from s where it is used, not loaded into
        # a local: the register allocator (most of -O1's time on such code) then sees only
        # this piece's own values live, not the ~1000 the whole function keeps.
        pending, lines = set(live_at.get(lo, ())), []
        for line, (reads, write) in zip(statements[lo:hi], uses[lo:hi]):
            if reads & pending:
                w = _WRITE.match(line)
                cut = w.end() if w else 0
                line = line[:cut] + _LOCAL.sub(
                    lambda m: f"s[{slots[m.group(0)]}]" if m.group(0) in pending
                    else m.group(0), line[cut:])
            if write is not None:
                pending.discard(write)
            lines.append(line)
        outputs = sorted(set(live_at.get(hi, ())) - pending)    # (the rest are in s still)
        names = {v for line in lines for v in _LOCAL.findall(line)} | set(outputs)
        part = f"{name}_part{k}"
        body = [f"REDYN_PART int {part}{_SIGNATURE} {{"]
        ordered = sorted(names, key=lambda v: int(v[1:]))
        for j in range(0, len(ordered), 12):
            body.append("  casadi_real " + ", ".join(ordered[j:j + 12]) + ";")
        body += lines
        body += [f"  s[{slots[v]}]={v};" for v in outputs]
        body += ["  return 0;", "}", ""]
        # (the helpers of the preamble renamed per part: each unit has its own copies)
        own = preamble[:prefix.start(1)] + f"{part}_" + preamble[prefix.end(1):]
        part_texts.append("#define CASADI_SYMBOL_EXPORT static\n" + own + _API
                          + "\n".join(body))
        calls.append(part)
    main = [_API] + [f"REDYN_PART int {p}{_SIGNATURE};" for p in calls]
    main.append(f"static int {fname}(const casadi_real** arg, casadi_real** res, "
                "casadi_int* iw, casadi_real* w, int mem) {")
    main.append(f"  casadi_real s[{max(len(slots), 1)}];")
    main.append("  int code;")
    main += [f"  if ((code = {p}(arg, res, iw, w, s))) return code;" for p in calls]
    main += ["  return 0;", "}", ""]
    return [preamble + "\n".join(main) + rest] + part_texts
