"""Did a change alter the compiled loop of any existing setup? Hashes of the generated sources.

For every built-in case and every ``examples/*.toml``, the SHA-256 of the module source that
:func:`tsfault.sim.specialise.specialise` generates (the source is the numba kernel's cache key,
so equal hashes mean the very same compiled code). Write the hashes in one checkout and
compare them in another:

    python benchmarks/kernel_sources.py --write /tmp/kernels-before.json   # old checkout
    python benchmarks/kernel_sources.py --compare /tmp/kernels-before.json # new checkout

``--compare`` exits 1 when a setup's source differs (and names it). ``--count`` prints how
many distinct kernels the setups need (the paper's cases alone: those of ``tsfault
reproduce``) and which of them differ only in numbers (their sources equal once every numeric
literal is masked): such a pair would be one kernel if those numbers were run-time data.

    python benchmarks/kernel_sources.py --count
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
from pathlib import Path

from tsfault import all_cases, build_case
from tsfault.app.resolve import build
from tsfault.errors import TsfaultError
from tsfault.sim.simulate import model_of
from tsfault.sim.specialise import specialise

ROOT = Path(__file__).resolve().parents[1]


def _source(setup) -> str:
    est, ctrl = setup.estimator, setup.controller
    return specialise(setup.plant, estimator=est, controller=ctrl, model=model_of(est, ctrl)).source


def sources() -> dict[str, str]:
    out = {case.name: _source(build_case(case.name)) for case in all_cases()}
    for path in sorted((ROOT / "examples").glob("*.toml")):
        try:
            out[f"examples/{path.name}"] = _source(build(path)[0])
        except TsfaultError as exc:  # e.g. a design that fails on this machine's solver
            print(f"skipped examples/{path.name}: {str(exc)[:100]}", file=sys.stderr)
    return out


def source_hashes(of: dict[str, str] | None = None) -> dict[str, str]:
    of = sources() if of is None else of
    return {name: hashlib.sha256(s.encode()).hexdigest() for name, s in of.items()}


_NUMBER = re.compile(r"(?<![A-Za-z_\d])\d+(\.\d*)?([eE][-+]?\d+)?")


def count(sources: dict[str, str]) -> None:
    """Print the distinct kernels of the setups and the groups that differ only in numbers."""
    by_source: dict[str, list[str]] = {}
    for name, source in sources.items():
        by_source.setdefault(source, []).append(name)
    by_shape: dict[str, list[str]] = {}
    for source, names in by_source.items():
        by_shape.setdefault(_NUMBER.sub("#", source), []).append(names[0])
    paper = {c.name for c in all_cases() if c.is_paper}
    n_paper = len({s for n, s in sources.items() if n in paper})
    print(f"{len(sources)} setups, {len(by_source)} distinct kernels "
          f"({n_paper} for the {len(paper)} paper cases of reproduce)")  # fmt: skip
    for names in by_shape.values():
        if len(names) > 1:
            print(f"differ only in numbers: {', '.join(names)}")
    print(f"{len(by_shape)} distinct once numbers are masked")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path)
    group.add_argument("--compare", type=Path)
    group.add_argument("--count", action="store_true")
    args = ap.parse_args()
    if args.count:
        count(sources())
        return 0
    hashes = source_hashes()
    if args.write:
        args.write.write_text(json.dumps(hashes, indent=2) + "\n")
        print(f"wrote {len(hashes)} source hashes to {args.write}")
        return 0
    ref = json.loads(args.compare.read_text())
    changed = sorted(k for k in ref.keys() & hashes.keys() if ref[k] != hashes[k])
    for name in changed:
        print(f"changed: {name}")
    print(f"{len(ref.keys() & hashes.keys())} setups compared, {len(changed)} changed")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
