"""What ``singletrack fit`` writes: the fitted vehicle TOML (the file's own text with each
fitted value replaced and commented) and the report (Markdown and HTML, with figures of the
model replaying the log before and after the fit)."""

from __future__ import annotations

import html
import math
import re
from pathlib import Path

import numpy as np

from ..params import Vehicle, load_vehicle
from .estimators import Estimate, FitResult
from .replay import SIGNALS, Replay

_LKY = {"tyre_model.front.lky": "tyre_front.b_per_rad", "tyre_model.rear.lky": "tyre_rear.b_per_rad"}


def _fmt(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return f"{float(value):.6g}"


def _set(lines: list[str], section: str, key: str, value, comment: str) -> bool:
    """Replace ``key = ...`` in ``[section]`` of a TOML text (one line per value), or add it
    at the top of the section when the section lacks it; False when there is no section."""
    inside, header = False, None
    for i, line in enumerate(lines):
        head = re.match(r"\s*\[([^\]]+)\]", line)
        if head:
            inside = head.group(1).strip() == section
            if inside:
                header = i
            continue
        m = re.match(rf"(\s*{re.escape(key)}\s*=\s*)", line)
        if inside and m:
            lines[i] = f"{m.group(1)}{_fmt(value)}  # {comment}"
            return True
    if header is None:
        return False
    lines.insert(header + 1, f"{key} = {_fmt(value)}  # {comment}")
    return True


def fitted_values(result: FitResult, vehicle: Vehicle) -> dict[str, tuple[object, Estimate]]:
    """vehicle file path -> (value, estimate): each identified value in the file's terms (a
    cornering stiffness scales the axle's LKY and its Magic Formula B alike; a gear ratio
    replaces its place in forward_ratios)."""
    out: dict[str, tuple[object, Estimate]] = {}
    ratios = list(vehicle.forward_ratios)
    gear_est = None
    for key, (value, est) in result.overrides().items():
        if key.startswith("gearbox.forward_ratios["):
            g = int(key[key.index("[") + 1 : -1])
            ratios[g - 1] = round(float(value), 4)  # type: ignore[arg-type]
            gear_est = est
        elif key in _LKY:
            factor = float(value)  # type: ignore[arg-type]
            b_key = _LKY[key]
            out[b_key] = (vehicle.get(b_key) * factor, est)
            table = vehicle.tyre_table or {}
            axle = table.get(key.split(".")[1], {})
            if "lky" in axle:
                out[key] = (float(axle["lky"]) * factor, est)
        else:
            out[key] = (value, est)
    if gear_est is not None:
        out["gearbox.forward_ratios"] = (ratios, gear_est)
        if vehicle.get("gearbox.ratio_method") != "manual":  # the ratios written are used only then
            out["gearbox.ratio_method"] = ("manual", gear_est)
    return out


def write_vehicle(path: Path, vehicle: Vehicle, values: dict[str, tuple[object, Estimate]], logs: str) -> Vehicle:
    """The vehicle file's text with every fitted value replaced, a comment on each naming the
    log, the fit and its interval; checked by loading it back."""
    src = Path(vehicle.path)
    if not src.is_file():
        from importlib import resources

        name = re.sub(r"^<built-in (.*)>$", r"\1", vehicle.path)
        src = Path(str(resources.files("singletrack") / "data" / "vehicles" / f"{name}.toml"))
    text = src.read_text(encoding="utf-8")
    lines = text.splitlines()
    for key, (value, est) in values.items():
        section, _, name = key.rpartition(".")
        comment = f"fitted: {logs}, {est.fit}; {est.name} {est.text()} (95 %)"
        if not _set(lines, section, name, value, comment):
            raise ValueError(f"{vehicle.path}: no line '{name} = ...' in [{section}] to write the fitted value into")
    tyre = vehicle.tyre_table.get("tyre_file") if vehicle.tyre_table else None
    if tyre and not Path(tyre).is_absolute() and vehicle.base_dir and (vehicle.base_dir / tyre).is_file():
        for i, line in enumerate(lines):
            if line.strip().startswith("tyre_file"):
                lines[i] = f'tyre_file = "{(vehicle.base_dir / tyre).resolve().as_posix()}"'
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return load_vehicle(path)


def _figure(path: Path, before: Replay, after: Replay, split: float | None, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(SIGNALS), 1, figsize=(9, 2.1 * len(SIGNALS)), sharex=True)
    for ax, (name, (label, unit)) in zip(axes, SIGNALS.items(), strict=True):
        ax.plot(after.t, after.logged[name], color="0.6", lw=0.8, label="log")
        ax.plot(before.t, before.model[name], color="tab:red", lw=1.0, label="before the fit")
        ax.plot(after.t, after.model[name], color="tab:blue", lw=1.0, label="after the fit")
        for a, _b in after.windows:
            ax.axvline(a, color="0.85", lw=0.5)
        if split is not None:
            ax.axvspan(split, after.t[-1], color="tab:orange", alpha=0.08)
        ax.set_ylabel(f"{label} [{unit}]")
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time [s]" + ("  (shaded: held out of the fit)" if split is not None else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def rms_rows(before: Replay, after: Replay, mask_fit, mask_held) -> list[tuple[str, str, float, float, float, float]]:
    rows = []
    for name, (label, unit) in SIGNALS.items():
        rows.append(
            (label, unit, before.rms(name, mask_fit), after.rms(name, mask_fit),
             before.rms(name, mask_held), after.rms(name, mask_held))
        )  # fmt: skip
    return rows


def held_mask(after: Replay, split: float | None) -> np.ndarray:
    """The replay's rows in the held-out part (none without a split)."""
    return after.t >= split if split is not None else np.zeros(len(after.t), dtype=bool)


def rms_table(source: str, before: Replay, after: Replay, split: float | None) -> dict:
    """One log's replay RMS errors as fit.json carries them (null where a signal is missing)."""
    held = held_mask(after, split)

    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    rows = [
        {"signal": label, "unit": unit, "fitted_part": [num(bf), num(af)], "held_out_part": [num(bh), num(ah)]}
        for label, unit, bf, af, bh, ah in rms_rows(before, after, ~held, held)
    ]
    return {"log": source, "before_after": rows}


def _n(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x:.3g}"


def write_report(
    out: Path,
    result: FitResult,
    written: dict[str, tuple[object, Estimate]],
    replays: list[tuple[str, Replay, Replay, float | None]],
    header: dict[str, str],
) -> tuple[Path, Path]:
    """fit_report.md and fit_report.html in ``out``, one figure per log."""
    md = ["# Vehicle fit", ""]
    md += [f"- **{k}**: {v}" for k, v in header.items()]
    md += ["", "## Fitted values", "", "| value | fitted | 95 % interval | file | written | fit | log segments |"]
    md += ["|---|---|---|---|---|---|---|"]
    written_est = {id(e) for _, e in written.values()}
    for e in result.estimates:
        if not e.identified:
            continue
        segs = ", ".join(f"{a:.1f}–{b:.1f} s" for _, a, b in e.segments[:6]) + (" …" if len(e.segments) > 6 else "")
        file_v = "–" if e.nominal is None else f"{e.nominal:.5g}"
        w = "yes" if id(e) in written_est else ("sensor" if e.sensor else "no")
        md.append(f"| {e.name} | {e.value:.5g} {e.unit} | ±{e.half:.2g} | {file_v} | {w} | {e.fit} | {segs} |")
    md += ["", "## What the log could not identify", ""]
    md += [f"- {r.text()}" for r in result.refusals] or ["- nothing"]
    md += ["", "## Replay: the model driven by the log's inputs", ""]
    md += [
        "Windows of 10 s, each from the logged speed, yaw rate and gear, on the logged road grade and bank; each car "
        "with the sensor terms (offsets, biases, the steering signal's delay) fitted for it on the fitted part, "
        "so that neither is judged with terms tuned to the other.",
        "",
    ]
    figures = []
    for k, (name, before, after, split) in enumerate(replays):
        held = held_mask(after, split)
        rows = rms_rows(before, after, ~held, held)
        md += [f"### {name}", "", "| RMS error | fitted part, before | after | held-out part, before | after |"]
        md += ["|---|---|---|---|---|"]
        for label, unit, bf, af, bh, ah in rows:
            md.append(f"| {label} [{unit}] | {_n(bf)} | {_n(af)} | {_n(bh)} | {_n(ah)} |")
        fig = f"replay_{k + 1}.png"
        _figure(out / fig, before, after, split, name)
        figures.append(fig)
        md += ["", f"![replay of {name}]({fig})", ""]
    md_path = out / "fit_report.md"
    md_path.write_text("\n".join(md) + "\n", encoding="utf-8")
    ht_path = out / "fit_report.html"
    ht_path.write_text(_html(md), encoding="utf-8")
    return md_path, ht_path


def _html(md: list[str]) -> str:
    """A plain HTML rendering of the report's Markdown (headings, lists, tables, images)."""
    body: list[str] = []
    table = listing = False
    for line in md:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not table:
                body.append("<table>")
                table = True
                body.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cells) + "</tr>")
            else:
                body.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if table:
            body.append("</table>")
            table = False
        if listing and not line.startswith("- "):
            body.append("</ul>")
            listing = False
        img = re.match(r"!\[(.*)\]\((.*)\)", line)
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
        elif line.startswith("- "):
            if not listing:
                body.append("<ul>")
                listing = True
            text = html.escape(line[2:]).replace("**", "")
            body.append(f"<li>{text}</li>")
        elif img:
            body.append(f'<img src="{html.escape(img.group(2))}" alt="{html.escape(img.group(1))}">')
        elif line:
            body.append(f"<p>{html.escape(line)}</p>")
    if table:
        body.append("</table>")
    if listing:
        body.append("</ul>")
    style = (
        "body{font-family:sans-serif;max-width:1000px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 6px;font-size:90%}"
    )
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>Vehicle fit</title>"
        f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )
