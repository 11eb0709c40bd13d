"""SHA-256 of every default output crowdscan's commands write, for refactors.

A refactor must leave the outputs byte-identical.  This script runs the
commands a user runs — ``simulate`` each preset, ``track`` (defaults and the
documented alternatives), ``count``, ``detect``, ``foreground``,
``evaluate``, ``demo`` — on seeded simulations and on the real recordings in
``../shared/data/real/``, and prints the hash of every result file as JSON::

    python benchmarks/output_hashes.py > now.json             # hash everything
    python benchmarks/output_hashes.py --check before.json    # exit 1 on any change
    python benchmarks/output_hashes.py --quick                # skip the slow runs
    python benchmarks/output_hashes.py --causal --check before.json

``--causal`` runs every ``track`` and the ``demo`` with ``--causal`` (the
causal tracker's output, without the offline stage that is their default
since this round) and hashes JSON without the keys this round added beside
the others (``hota``, ``deta``, ``assa``, ``loca``): with it, a check against
hashes made before the offline stage and HOTA existed must find no change.

``config.toml`` / ``foreground.toml`` (the effective configuration) and the
demo's timing files are not hashed: they are the configuration's text and
wall-clock times, not results.  The hashes depend on numpy's and the
machine's floating point, so compare runs of one machine and environment.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"
CLI = str(Path(sys.executable).with_name("crowdscan"))

# (preset, seconds, seed): short enough to run in a minute, long enough that
# every stage (births, groups, merges, RBMC-DAF, deletions) acts
SIMULATIONS = (("hall", 30.0, 3), ("lab", 30.0, 12), ("corridor", 30.0, 1), ("crowd", 15.0, 2))
LEGS = ("hall", "corridor", "crowd")
HASHED = (".csv", ".mcap", ".npz", ".json")
SKIPPED = ("timings.json",)
NEW_KEYS = ("hota", "deta", "assa", "loca")
"""JSON keys added after the base hashes (HOTA): left out of the hashes with ``--causal``."""


def _run(args: list[str], cwd: Path) -> None:
    done = subprocess.run([CLI, *args], cwd=cwd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"crowdscan {' '.join(args)}: exit {done.returncode}: "
                         f"{done.stderr.strip().splitlines()[-1:]}")


def _without_new_keys(node: object) -> object:
    if isinstance(node, dict):
        return {k: _without_new_keys(v) for k, v in node.items() if k not in NEW_KEYS}
    if isinstance(node, list):
        return [_without_new_keys(v) for v in node]
    return node


def _old_json(text: str) -> str:
    """``text`` (JSON written with indent 2) as it was before the new keys."""
    end = text[len(text.rstrip("\n")):]
    return json.dumps(_without_new_keys(json.loads(text)), indent=2) + end


def _digest(path: Path, causal: bool = False) -> str:
    if causal and path.suffix == ".json":
        return hashlib.sha256(_old_json(path.read_text()).encode()).hexdigest()
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _files(folder: Path) -> Iterator[Path]:
    for path in sorted(folder.rglob("*")):
        if path.is_file() and path.suffix in HASHED and path.name not in SKIPPED:
            yield path


def _steps(quick: bool) -> Iterator[tuple[str, list[str]]]:
    """(output folder, command arguments) in the order they must run."""
    for name, seconds, seed in SIMULATIONS:
        sim = f"sim/{name}"
        yield sim, ["simulate", name, "--out", sim, "--duration", str(seconds),
                    "--seed", str(seed), "--quiet"]
        rec, empty = f"{sim}/recording.mcap", f"{sim}/background.mcap"
        mode = ["--mode", "legs" if name in LEGS else "bodies"]
        yield f"track/{name}", ["track", rec, "--out", f"track/{name}", *mode]
        yield f"track_learn/{name}", ["track", rec, "--out", f"track_learn/{name}", *mode,
                                      "--learn", empty]
        yield f"track_indep/{name}", ["track", rec, "--out", f"track_indep/{name}", *mode,
                                      "--learn", empty, "--association", "independent"]
        if not quick:
            yield f"track_occ/{name}", ["track", rec, "--out", f"track_occ/{name}", *mode,
                                        "--background", "occupancy"]
        yield f"eval/{name}.json", ["evaluate", f"track_learn/{name}/tracks.csv",
                                    f"{sim}/gt.csv", "--json"]
        if name in LEGS:
            yield f"detect/{name}", ["detect", rec, "--out", f"detect/{name}", "--learn", empty]
            yield f"detect_clu/{name}", ["detect", rec, "--out", f"detect_clu/{name}",
                                         "--learn", empty, "--detector", "clustering"]
        else:
            yield f"count/{name}", ["count", rec, "--out", f"count/{name}", "--learn", empty]
            yield f"count_thr/{name}", ["count", rec, "--out", f"count_thr/{name}",
                                        "--learn", empty, "--method", "threshold"]
        yield f"foreground/{name}", ["foreground", rec, "--out", f"foreground/{name}",
                                     "--learn", empty]
    bag = str(REAL / "demo_stationary_simple_environment.bag")
    if Path(bag).is_file():
        yield "real/track", ["track", bag, "--out", "real/track"]
        yield "real/track_indep", ["track", bag, "--out", "real/track_indep",
                                   "--association", "independent"]
        yield "real/detect", ["detect", bag, "--out", "real/detect"]
        yield "real/count", ["count", bag, "--out", "real/count"]
    if not quick:
        yield "demo", ["demo", "--out", "demo", "--duration", "20", "--extra-duration", "10"]
        if (REAL / "person_following_outdoor_1.bag.zip").is_file():
            yield "real/following", ["track", "following.bag", "--out", "real/following"]


def _causal(args: list[str]) -> list[str]:
    """``args`` of a ``track`` or ``demo`` run with ``--causal``."""
    return [*args, "--causal"] if args[0] in ("track", "demo") else args


def hash_outputs(work: Path, quick: bool, log: bool, causal: bool = False) -> dict[str, str]:
    """Run every step in ``work`` and hash what each wrote."""
    out: dict[str, str] = {}
    zipped = REAL / "person_following_outdoor_1.bag.zip"
    if not quick and zipped.is_file():
        with zipfile.ZipFile(zipped) as z:
            member = next(n for n in z.namelist() if n.endswith(".bag"))
            with z.open(member) as src, (work / "following.bag").open("wb") as dst:
                shutil.copyfileobj(src, dst)
    for target, args in _steps(quick):
        if causal:
            args = _causal(args)
        if log:
            print(f"crowdscan {' '.join(args)}", file=sys.stderr)
        if target.endswith(".json"):
            done = subprocess.run([CLI, *args], cwd=work, capture_output=True, text=True,
                                  check=True)
            text = _old_json(done.stdout) if causal else done.stdout
            out[target] = hashlib.sha256(text.encode()).hexdigest()
            continue
        _run(args, work)
        for path in _files(work / target):
            out[str(path.relative_to(work))] = _digest(path, causal)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", type=Path, help="compare with these hashes; exit 1 on change")
    parser.add_argument("--quick", action="store_true", help="skip the slowest runs")
    parser.add_argument("--keep", type=Path, help="run in this folder and keep the outputs")
    parser.add_argument("--causal", action="store_true",
                        help="track and demo with --causal; JSON without the keys added since")
    args = parser.parse_args()
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
        hashes = hash_outputs(args.keep, args.quick, True, args.causal)
    else:
        with tempfile.TemporaryDirectory(prefix="crowdscan-hashes-") as tmp:
            hashes = hash_outputs(Path(tmp), args.quick, True, args.causal)
    if args.check is None:
        print(json.dumps(hashes, indent=1, sort_keys=True))
        return 0
    before: dict[str, str] = json.loads(args.check.read_text())
    changed = [k for k in sorted(hashes) if k in before and before[k] != hashes[k]]
    missing = [k for k in sorted(before) if k not in hashes]
    for k in changed:
        print(f"changed: {k}", file=sys.stderr)
    for k in missing:
        print(f"not written: {k}", file=sys.stderr)
    same = len(hashes) - len(changed) - len([k for k in hashes if k not in before])
    print(json.dumps({"same": same, "changed": len(changed), "missing": len(missing),
                      "new": [k for k in sorted(hashes) if k not in before]}))
    return 1 if changed or missing else 0


if __name__ == "__main__":
    sys.exit(main())
