"""Generate the docs' parameter tables (from the specs) and the rates table (from JSON).

The tables live in marked blocks (``<!-- KEY -->`` ... ``<!-- /KEY -->``) of the Markdown
documents (README.md, docs/*.md, bench/README.md): the parameter tables in
docs/interfaces.md, the rates table in docs/control_law.md. Each block must appear in
exactly one document; moving a block to another document needs no change here.

    .venv/bin/python docs/gen_tables.py          # rewrite the marked blocks
    .venv/bin/python docs/gen_tables.py --check  # exit 1 if a document is out of date
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ssmr_common.params import Spec  # noqa: E402
from ssmr_control.params import CONTROLLER_SPEC  # noqa: E402
from ssmr_sim.params import SIM_SPEC  # noqa: E402
from ssmr_study.metrics import fmt  # noqa: E402


def documents() -> list[Path]:
    """The Markdown documents of the repository that may hold generated blocks."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "bench" / "README.md"]


def _default(p) -> str:
    d = p.default
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, (list, tuple)):
        return "[" + ", ".join(f"{v:g}" for v in d) + "]"
    if isinstance(d, float):
        return f"{d:g}"
    return str(d) if d != "" else "''"


def params_table(spec: Spec) -> str:
    rows = ["| parameter | default | allowed | meaning |", "|---|---|---|---|"]
    for p in spec:
        ro = " (read-only)" if p.read_only else ""
        allowed = p.range_text().replace("|", "\\|")
        rows.append(f"| `{p.name}` | `{_default(p)}` | {allowed} | {p.description}{ro} |")
    return "\n".join(rows)


def rates_table(path: Path) -> str:
    if not path.exists():
        return "(run `python bench/bench_rates.py --json bench/results/rates.json`)"
    rows = json.loads(path.read_text())
    out = [f"Command: `python bench/bench_rates.py --json {path.relative_to(ROOT)}`.", "",
           "| Γ | rate (Hz) | law | converged | heading settle (s) | position settle (s) |"
           " final position (m) | final heading (rad) | max \\|v_x ω\\| | ICR outside |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(
            f"| {r['gamma']:g} | {r['rate']:g} | {r['law']} | "
            f"{'yes' if r['converged'] else '**no**'} | {fmt(r['heading_settle_time'])} | "
            f"{fmt(r['position_settle_time'])} | {fmt(r['final_position_error'])} | "
            f"{fmt(r['final_heading_error'])} | {fmt(r['max_abs_vx_omega'])} | "
            f"{100 * r['icr_outside_fraction']:.2f} % |")
    return "\n".join(out)


def blocks() -> dict[str, str]:
    return {
        "params:ssmr_controller": params_table(CONTROLLER_SPEC),
        "params:ssmr_sim": params_table(SIM_SPEC),
        "rates-table": rates_table(ROOT / "bench" / "results" / "rates.json"),
    }


def _pattern(key: str) -> re.Pattern:
    return re.compile(rf"(<!-- {re.escape(key)} -->\n).*?(<!-- /{re.escape(key)} -->)", re.S)


def render_all(texts: dict[Path, str]) -> dict[Path, str]:
    """The documents with every generated block rewritten; each key in exactly one document."""
    out = dict(texts)
    for key, body in blocks().items():
        pat = _pattern(key)
        holders = [path for path, text in out.items() if pat.search(text)]
        if len(holders) != 1:
            where = ", ".join(str(h.relative_to(ROOT)) for h in holders) or "no document"
            raise SystemExit(f"<!-- {key} --> must be in exactly one document, found in {where}")
        path = holders[0]
        out[path] = pat.sub(lambda m, b=body: m.group(1) + b + "\n" + m.group(2), out[path])
    return out


def main() -> int:
    texts = {path: path.read_text() for path in documents() if path.exists()}
    new = render_all(texts)
    stale = [path for path in texts if new[path] != texts[path]]
    if "--check" in sys.argv:
        for path in stale:
            print(f"{path.relative_to(ROOT)} is out of date: run python docs/gen_tables.py",
                  file=sys.stderr)
        return 1 if stale else 0
    for path in stale:
        path.write_text(new[path])
    return 0


if __name__ == "__main__":
    sys.exit(main())
