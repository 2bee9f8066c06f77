"""Regenerate every run-derived number the README and docs/ quote about the study.

Rewrites the generated blocks (``<!-- BEGIN refresh_docs:NAME -->`` ... ``<!-- END
refresh_docs:NAME -->``, see ``orchestrator.experiments.study_report.DOC_BLOCKS``) of README.md and
docs/study.md from a quick and a full study, stores what the blocks were rendered from in
``docs/data/study_digest.json`` and copies the full study's Figure 6/7 equivalents to
``docs/img/study_figure6_deflections.png`` and ``docs/img/study_figure7_accelerations.png``.

    python bench/refresh_docs.py --run                       # runs both studies (≈ 4-6 min on 2 cores)
    python bench/refresh_docs.py --quick DIR --full DIR      # from existing study folders (study.json)
    python bench/refresh_docs.py --check                     # exit 1 if a block differs from the digest

Each block names the command that produced it and the track FMU GUID.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DIGEST = ROOT / "docs" / "data" / "study_digest.json"
FIGURES = {"figure6_deflections.png": "study_figure6_deflections.png",
           "figure7_accelerations.png": "study_figure7_accelerations.png"}


def render(digest: dict) -> dict[Path, str]:
    """{file: new text} with every generated block rendered from ``digest`` ({quick, full})."""
    from fmu_common.variables import replace_generated_block
    from orchestrator.experiments.study_report import DOC_BLOCKS, doc_blocks

    blocks = doc_blocks(digest.get("quick"), digest.get("full"))
    out: dict[Path, str] = {}
    for tag, rel in DOC_BLOCKS.items():
        path = ROOT / rel
        text = out.get(path, path.read_text(encoding="utf-8"))
        out[path] = replace_generated_block(text, tag, blocks[tag])
    return out


def _load(d: Path | None) -> dict | None:
    if d is None:
        return None
    return json.loads((Path(d) / "study.json").read_text(encoding="utf-8"))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", action="store_true", help="run `railtrack study --quick` and `railtrack study` first")
    p.add_argument("--work", default="/tmp/refresh_docs", help="output folder of --run (default: %(default)s)")
    p.add_argument("--fmu-dir", default=str(ROOT / "build"), help="FMU folder for --run (default: build/)")
    p.add_argument("--workers", type=int, default=None, help="worker processes for --run")
    p.add_argument("--quick", type=Path, help="folder of a finished `railtrack study --quick`")
    p.add_argument("--full", type=Path, help="folder of a finished `railtrack study`")
    p.add_argument("--check", action="store_true", help="only compare the docs with the stored digest")
    a = p.parse_args(argv)
    from orchestrator.experiments.study_report import doc_digest

    if a.check:
        digest = json.loads(DIGEST.read_text(encoding="utf-8"))
        stale = [str(f.relative_to(ROOT)) for f, t in render(digest).items() if f.read_text(encoding="utf-8") != t]
        print("stale generated blocks in: " + ", ".join(stale) if stale else "generated blocks are current")
        return 1 if stale else 0
    if a.run:  # the commands themselves, each in its own process (their wall times are quoted)
        import subprocess

        work = Path(a.work)
        a.quick, a.full = work / "quick", work / "full"
        for out, quick in ((a.quick, True), (a.full, False)):
            shutil.rmtree(out, ignore_errors=True)
            cmd = [sys.executable, "-m", "orchestrator.cli", "study", "--out", str(out), "--fmu-dir", a.fmu_dir]
            cmd += (["--quick"] if quick else []) + (["--workers", str(a.workers)] if a.workers else [])
            subprocess.run(cmd, check=True, cwd=ROOT)
    if a.quick is None and a.full is None:
        p.error("give --run, or --quick DIR and/or --full DIR")
    digest = {"quick": doc_digest(_load(a.quick)), "full": doc_digest(_load(a.full))}
    DIGEST.parent.mkdir(parents=True, exist_ok=True)
    DIGEST.write_text(json.dumps(digest, indent=1, sort_keys=True, allow_nan=False, default=str) + "\n",
                      encoding="utf-8")
    for f, t in render(json.loads(DIGEST.read_text(encoding="utf-8"))).items():
        f.write_text(t, encoding="utf-8")
        print(f"rewrote the generated blocks of {f.relative_to(ROOT)}")
    fig_src = a.full or a.quick
    for src, dst in FIGURES.items():
        if (Path(fig_src) / src).is_file():
            shutil.copy2(Path(fig_src) / src, ROOT / "docs" / "img" / dst)
            print(f"copied {src} -> docs/img/{dst}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
