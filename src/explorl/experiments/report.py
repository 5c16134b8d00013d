"""Statistics of an experiment and its report: Markdown with PNG figures, and one self-contained HTML page.

Per selector and set size: runs, completed / not completed, mean and 95 % CI of the exploration time
over completed runs and over all runs (unfinished runs at the budget, so a policy cannot look fast by
failing), coverage, path length, map IoU and F1 against the truth, SSIM, ATE; paired differences
between selectors on the same seeds (largest set).
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from explorl.core.fileio import atomic_write_bytes, atomic_write_text
from explorl.experiments.runner import ExperimentSpec, _safe
from explorl.experiments.stats import (
    PAIRED_HEADER,
    CompletionCurve,
    completion_curve,
    holm,
    logrank_p,
    mean_ci,
    paired_differences,
    with_holm,
)
from explorl.store.db import EpisodeRow


@dataclass(frozen=True)
class SetStats:
    selector: str
    rounds: int
    runs: int
    completed: int
    failed: int
    time_all_mean: float
    time_all_ci: float
    time_completed_mean: float
    time_completed_ci: float
    coverage: float
    path_m: float
    free_iou: float
    free_f1: float
    ssim: float
    ate_m: float

    def row(self) -> tuple[str, ...]:
        def f(v: float, d: int = 0) -> str:
            return "-" if not math.isfinite(v) else f"{v:.{d}f}"

        return (
            self.selector,
            str(self.rounds),
            f"{self.completed}/{self.runs}" + (f" ({self.failed} failed)" if self.failed else ""),
            f"{f(self.time_all_mean)} ± {f(self.time_all_ci)}",
            f"{f(self.time_completed_mean)} ± {f(self.time_completed_ci)}",
            f(100 * self.coverage, 1),
            f(self.path_m),
            f(self.free_iou, 3),
            f(self.free_f1, 3),
            f(self.ssim, 3),
            f(self.ate_m, 3),
        )


STATS_HEADER = [
    "selector",
    "rounds",
    "completed",
    "time, all runs [s]",
    "time, completed [s]",
    "coverage_free %",
    "path [m]",
    "free IoU",
    "free F1",
    "SSIM",
    "ATE [m]",
]


def _mean(vals: list[Any]) -> float:
    v = [x for x in vals if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if v else math.nan


def set_stats(spec: ExperimentSpec, episodes: list[EpisodeRow]) -> list[SetStats]:
    out = []
    for sel in spec.selectors:
        for n in sorted(spec.rounds):
            eps = _episodes_of(sel, set(spec.set_seeds(n)), episodes)
            ok = [e for e in eps if not e.metrics.get("failed")]
            t_all = mean_ci(e.metrics["exploration_time"] for e in ok) if ok else (math.nan, math.nan)
            comp = [e for e in ok if e.metrics.get("completed")]
            t_c = mean_ci(e.metrics["exploration_time"] for e in comp) if comp else (math.nan, math.nan)
            out.append(
                SetStats(
                    _sel_name(sel, eps[0]) if eps else sel,
                    n,
                    len(ok),
                    len(comp),
                    len(eps) - len(ok),
                    *t_all,
                    *t_c,
                    _mean([e.metrics.get("coverage_free", e.metrics.get("coverage")) for e in ok]),
                    _mean([e.metrics.get("path_length") for e in ok]),
                    _mean([e.metrics.get("similarity", {}).get("free_iou") for e in ok]),
                    _mean([e.metrics.get("similarity", {}).get("free_f1") for e in ok]),
                    _mean([e.metrics.get("similarity", {}).get("ssim") for e in ok]),
                    _mean([e.metrics.get("ate") for e in ok]),
                )
            )
    return out


def _episodes_of(sel: str, seeds: set[int], episodes: list[EpisodeRow]) -> list[EpisodeRow]:
    """The episodes of spec selector ``sel`` on ``seeds`` (failed ones included)."""
    return [
        e for e in episodes if e.seed in seeds and e.metrics.get("selector", e.selector) == _sel_name(sel, e)
    ]


def _sel_name(spec_selector: str, e: EpisodeRow | None = None) -> str:
    """The stored selector name of a spec entry (``dqn:path/model.pt`` is stored as ``dqn:model.pt``)."""
    if spec_selector.startswith("dqn:"):
        return "dqn:" + Path(spec_selector[4:]).name
    return spec_selector


def _pyplot():  # type: ignore[no-untyped-def]
    from explorl.viz.plots import _pyplot as p

    return p()


def _save(fig: Any, path: Path) -> Path:
    from explorl.viz.plots import save_figure

    return save_figure(fig, path)


def plot_times(stats: list[SetStats], path: Path, title: str) -> Path:
    """The paper's bar chart: mean exploration time (all runs) per set size and selector, 95 % CI."""
    plt = _pyplot()
    sels = list(dict.fromkeys(s.selector for s in stats))
    sizes = sorted({s.rounds for s in stats})
    fig, ax = plt.subplots(figsize=(min(16.0, max(6.0, 0.3 * len(sizes) * len(sels))), 4.5))
    w = 0.8 / len(sels)
    cmap = plt.get_cmap("tab20" if len(sels) > 10 else "tab10")
    for i, sel in enumerate(sels):
        ss = [next(s for s in stats if s.selector == sel and s.rounds == n) for n in sizes]
        means, cis = [s.time_all_mean for s in ss], [s.time_all_ci for s in ss]
        ax.bar(
            np.arange(len(sizes)) + i * w, means, w, yerr=cis, label=sel, capsize=2, color=cmap(i % cmap.N)
        )
    ax.set_xticks(np.arange(len(sizes)) + w * (len(sels) - 1) / 2, [f"{n} rounds" for n in sizes])
    ax.set_ylabel("exploration time [s] (unfinished at the budget)")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=1 + len(sels) // 12)
    return _save(fig, path)


def plot_completed(stats: list[SetStats], path: Path, title: str) -> Path:
    plt = _pyplot()
    n = max(s.rounds for s in stats)
    ss = [s for s in stats if s.rounds == n]
    fig, ax = plt.subplots(figsize=(min(16.0, max(5.0, 0.6 * len(ss))), 3.5))
    x = np.arange(len(ss))
    ax.bar(x, [s.completed for s in ss], label="completed", color="#4c9a2a")
    ax.bar(
        x,
        [s.runs - s.completed for s in ss],
        bottom=[s.completed for s in ss],
        label="not completed",
        color="#c44",
    )
    ax.set_xticks(x, [s.selector for s in ss], rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(f"runs (set of {n})")
    ax.set_ylim(0, n * 1.05)
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(title)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside the bars, not on them
    return _save(fig, path)


def _largest_set_runs(
    spec: ExperimentSpec, episodes: list[EpisodeRow]
) -> dict[str, tuple[list[float], list[bool]]]:
    """Per selector of the largest set: (exploration times, completed) of its runs that did not fail."""
    seeds = set(spec.set_seeds(max(spec.rounds)))
    out: dict[str, tuple[list[float], list[bool]]] = {}
    for sel in spec.selectors:
        ok = [e for e in _episodes_of(sel, seeds, episodes) if not e.metrics.get("failed")]
        if ok:
            times = [float(e.metrics["exploration_time"]) for e in ok]
            out[_sel_name(sel, ok[0])] = (times, [bool(e.metrics.get("completed")) for e in ok])
    return out


def completion_curves(spec: ExperimentSpec, episodes: list[EpisodeRow]) -> list[CompletionCurve]:
    """Kaplan-Meier completion curves of the largest set, one per selector (unfinished runs censored
    at the budget)."""
    return [completion_curve(name, *r) for name, r in _largest_set_runs(spec, episodes).items()]


def plot_completion_km(curves: list[CompletionCurve], path: Path, title: str, budget: float | None) -> Path:
    """Fraction of runs completed by time t (Kaplan-Meier; unfinished runs censored at the budget)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    cmap = plt.get_cmap("tab20" if len(curves) > 10 else "tab10")
    for i, c in enumerate(curves):
        t = np.concatenate([[0.0], c.t])
        f = np.concatenate([[0.0], c.fraction])
        label = f"{c.selector} ({c.completed}/{c.runs})"
        ax.step(t, 100 * f, where="post", color=cmap(i % cmap.N), label=label)
    if budget:
        ax.axvline(budget, color="0.5", lw=0.8, ls="--")
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("runs completed [%] (Kaplan-Meier)")
    ax.set_ylim(0, 102)
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, path)


def logrank_rows(spec: ExperimentSpec, episodes: list[EpisodeRow]) -> list[tuple[str, ...]]:
    """Log-rank tests of time to completion between every pair of selectors (largest set), Holm-adjusted
    together: (selector, vs, KM median of each, p, adjusted p, verdict at 5 %)."""
    runs = _largest_set_runs(spec, episodes)
    names = list(runs)
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1 :]]
    ps = [logrank_p(*runs[a], *runs[b]) for a, b in pairs]
    adj = holm(ps)
    medians = {n: completion_curve(n, *runs[n]).median_s for n in names}

    def num(v: float, fmt: str, missing: str = "-") -> str:
        return missing if not math.isfinite(v) else format(v, fmt)

    rows: list[tuple[str, ...]] = []
    for (a, b), p, q in zip(pairs, ps, adj, strict=True):
        verdict = "differ" if math.isfinite(q) and q < 0.05 else "no difference"
        meds = (num(medians[a], ".0f", "not reached"), num(medians[b], ".0f", "not reached"))
        rows.append((a, b, *meds, num(p, ".3f"), num(q, ".3f"), verdict))
    return rows


LOGRANK_HEADER = [
    "selector", "vs", "median completion [s]", "vs's median [s]", "log-rank p", "p (Holm)", "at 5 %",
]  # fmt: skip


def small_sample_warning(stats: list[SetStats], n_diffs: int) -> str | None:
    """A visible warning when the runs per selector are too few for the comparisons the report makes:
    fewer than 10 in the largest set, or a CI wider than its mean."""
    if not stats:
        return None
    n = max(s.rounds for s in stats)
    big = [s for s in stats if s.rounds == n]
    wide = [s.selector for s in big if math.isfinite(s.time_all_ci) and s.time_all_ci > 0.5 * s.time_all_mean]
    runs = min(s.runs for s in big)
    if runs >= 10 and not wide:
        return None
    why = [f"{runs} runs per selector in the largest set"]
    if wide:
        why.append(f"95 % CIs wider than half the mean for {', '.join(wide)}")
    return (
        "**Warning: too few runs for the comparisons below** (" + "; ".join(why) + f"; {n_diffs} paired "
        "comparisons, Holm-adjusted). Treat every difference here as a smoke test, not a finding; run "
        "sets of >= 10 (`--rounds 10,20`) for claims."
    )


def plot_coverage_curves(spec: ExperimentSpec, episodes: list[EpisodeRow], path: Path) -> Path:
    from explorl.viz.plots import plot_coverage

    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for e in episodes:
        cc = e.metrics.get("coverage_curve")
        if cc and not e.metrics.get("failed"):
            curves.setdefault(e.selector, []).append((np.array(cc["t"]), np.array(cc["coverage"])))
    budget = max((e.metrics.get("budget") or 0.0) for e in episodes) or None
    return plot_coverage(curves, path, title=f"{spec.world}: coverage", budget_s=budget)


def map_grid(spec: ExperimentSpec, artifacts: Path, path: Path, per_selector: int = 4) -> Path | None:
    """A grid of finished maps: one row per selector (its full name), its first seeds (labelled),
    with the estimated trajectory and the truth's walls where the run recorded them."""
    from PIL import Image, ImageDraw

    rows = []
    for sel in spec.selectors:
        ims = []
        for k in spec.seeds[:per_selector]:
            base = artifacts / "maps" / f"{_safe(sel)}_{k}"
            f = base.with_name(base.name + "_annotated.png")
            f = f if f.exists() else base.with_name(base.name + ".png")
            if f.exists():
                ims.append((k, Image.open(f).convert("RGB")))
        if ims:
            rows.append((_sel_name(sel), ims))
    if not rows:
        return None
    tw, label_w, top = 220, 170, 14
    cells = [[(k, im.resize((tw, max(1, int(im.height * tw / im.width))))) for k, im in r] for _, r in rows]
    th = max(im.height for r in cells for _, im in r) + top
    canvas = Image.new("RGB", (label_w + tw * max(len(r) for r in cells), th * len(rows)), "white")
    d = ImageDraw.Draw(canvas)
    for i, ((sel, _), r) in enumerate(zip(rows, cells, strict=True)):
        words = [sel[j : j + 26] for j in range(0, len(sel), 26)]  # the whole name, wrapped
        for li, w in enumerate(words):
            d.text((4, i * th + th // 2 - 6 * len(words) + 12 * li), w, fill="black")
        for j, (k, im) in enumerate(r):
            d.text((label_w + j * tw + 4, i * th + 1), f"seed {k}", fill="black")
            canvas.paste(im, (label_w + j * tw, i * th + top))
    import io

    buf = io.BytesIO()
    canvas.save(buf, format="PNG")
    atomic_write_bytes(path, buf.getvalue())
    return path


def _md_table(header: list[str], rows: list[tuple[str, ...]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def write_report(
    spec: ExperimentSpec,
    episodes: list[EpisodeRow],
    artifacts: str | Path,
    extra_sections: list[tuple[str, str]] | None = None,
    extra_figures: list[tuple[str, Path]] | None = None,
    command: str = "",
) -> tuple[Path, Path, list[SetStats]]:
    """Write ``report.md`` (+ PNGs) and a self-contained ``report.html`` into ``artifacts``."""
    artifacts = Path(artifacts)
    stats = set_stats(spec, episodes)
    figs: list[tuple[str, Path]] = []
    if any(s.runs for s in stats):
        figs.append(("Exploration time per set size", plot_times(stats, artifacts / "times.png", spec.world)))
        figs.append(
            ("Completed and not completed", plot_completed(stats, artifacts / "completed.png", spec.world))
        )
        figs.append(("Coverage over time", plot_coverage_curves(spec, episodes, artifacts / "coverage.png")))
        budget = max((e.metrics.get("budget") or 0.0) for e in episodes) or None
        curves = completion_curves(spec, episodes)
        if curves:
            title = f"{spec.world}: completion over time (set of {max(spec.rounds)})"
            km = plot_completion_km(curves, artifacts / "completion_km.png", title, budget)
            figs.append(
                ("Runs completed over time (Kaplan-Meier; unfinished runs censored at the budget)", km)
            )
        grid = map_grid(spec, artifacts, artifacts / "maps.png")
        if grid is not None:
            figs.append(("Finished maps (first seeds; green: the trajectory, blue: the true walls)", grid))
        if (artifacts / "reference.png").exists():
            figs.append(("The true map (the reference of the map scores)", artifacts / "reference.png"))
    for title, f in extra_figures or []:  # figures made elsewhere (the loss curves) go beside the report
        local = artifacts / f.name
        if f.resolve() != local.resolve():
            atomic_write_bytes(local, f.read_bytes())
        figs.append((title, local))
    results = [
        {"world": spec.world, "selector": e.selector, "seed": e.seed, **e.metrics}
        for e in episodes
        if not e.metrics.get("failed") and e.seed in set(spec.seeds)
    ]
    names = [_sel_name(s, episodes[0]) if episodes else s for s in spec.selectors]
    diffs = [
        d
        for i, sel in enumerate(names)
        for d in paired_differences(results, sel)
        if d.baseline in names[i + 1 :]
    ]
    diffs = with_holm(diffs)
    failed = [e for e in episodes if e.metrics.get("failed")]
    md = [f"# Experiment `{spec.name}`: {spec.world}", ""]
    if command:
        md += [f"Reproduce: `{command}`", ""]
    md += [
        f"Selectors: {', '.join(names)}; sets of {', '.join(map(str, sorted(spec.rounds)))} rounds "
        f"(nested: the set of N is the first N of seeds {_seed_text(spec.seeds)}); "
        f"{'perfect localisation' if spec.perfect_slam else 'SLAM on'}.",
        "",
    ]
    warning = small_sample_warning(stats, len(diffs))
    if warning:
        md += [warning, ""]
    md += [
        "## Per selector and set",
        _md_table(STATS_HEADER, [s.row() for s in stats]),
        "",
    ]
    if diffs:
        md += [
            "## Paired differences (same seeds, largest set)",
            "Exploration time with unfinished runs at the budget; p from a paired t-test, Holm-adjusted over "
            "every comparison in the table.",
            "",
            _md_table(PAIRED_HEADER, [d.row() for d in diffs]),
            "",
        ]
    lr = logrank_rows(spec, episodes) if any(s.runs for s in stats) else []
    if lr:
        md += [
            "## Time to completion (unfinished runs censored, not counted at the budget)",
            "Kaplan-Meier median completion time and the log-rank test per pair, Holm-adjusted.",
            "",
            _md_table(LOGRANK_HEADER, lr),
            "",
        ]
    for title, body in extra_sections or []:
        md += [f"## {title}", body, ""]
    if failed:
        md += ["## Failed episodes", ""]
        md += [
            f"- {e.selector} seed {e.seed}: `{e.metrics.get('error', '').strip().splitlines()[-1]}`"
            for e in failed
        ]
        md += [""]
    for title, f in figs:
        md += [f"## {title}", f"![{title}]({f.name})", ""]
    md_path = artifacts / "report.md"
    text = "\n".join(md) + "\n"
    atomic_write_text(md_path, text)
    html_path = artifacts / "report.html"
    atomic_write_text(html_path, _html(text, artifacts))
    atomic_write_text(artifacts / "stats.json", json.dumps([asdict(s) for s in stats], indent=1) + "\n")
    return md_path, html_path, stats


def _html(md: str, folder: Path) -> str:
    """A small Markdown -> HTML for the report's own subset (headings, tables, lists, images, code),
    with every image inlined as base64 so the page stands alone."""
    out = ["<!doctype html><html><head><meta charset='utf-8'><title>explorl report</title><style>",
           "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}",
           "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:3px 6px}",
           "th{background:#eee}img{max-width:100%}code{background:#f4f4f4}</style></head><body>"]  # fmt: skip
    lines = md.splitlines()
    i = 0

    def inline(s: str) -> str:
        s = html.escape(s)
        return re.sub(r"`([^`]+)`", r"<code>\1</code>", s)

    while i < len(lines):
        ln = lines[i]
        if ln.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            out.append("<table><tr>" + "".join(f"<th>{inline(c)}</th>" for c in rows[0]) + "</tr>")
            out += ["<tr>" + "".join(f"<td>{inline(c)}</td>" for c in r) + "</tr>" for r in rows[2:]]
            out.append("</table>")
            continue
        m = re.match(r"!\[(.*)\]\((.*)\)", ln)
        if m:
            f = folder / m.group(2)
            if f.exists():
                b64 = base64.b64encode(f.read_bytes()).decode()
                out.append(f"<p><img alt='{html.escape(m.group(1))}' src='data:image/png;base64,{b64}'></p>")
        elif ln.startswith("## "):
            out.append(f"<h2>{inline(ln[3:])}</h2>")
        elif ln.startswith("# "):
            out.append(f"<h1>{inline(ln[2:])}</h1>")
        elif ln.startswith("- "):
            out.append(f"<ul><li>{inline(ln[2:])}</li></ul>")
        elif ln.strip():
            out.append(f"<p>{inline(ln)}</p>")
        i += 1
    out.append("</body></html>")
    return "\n".join(out)


def cnn_section(spec: ExperimentSpec, artifacts: str | Path, models: tuple[str, ...]) -> tuple[str, str]:
    """The paper's CNN similarity of every finished map against the truth rendered on the same grid
    (``reference.png``): mean score and share >= 75 per selector and model."""
    from PIL import Image

    from explorl.core.errors import ExplorlError
    from explorl.experiments.cnn_similarity import SIMILAR_THRESHOLD, CnnSimilarity

    artifacts = Path(artifacts)
    ref_path = artifacts / "reference.png"
    if not ref_path.exists():
        raise ExplorlError(f"{ref_path}: no reference map (run the experiment first)")
    ref = np.asarray(Image.open(ref_path).convert("RGB"))
    cnn = CnnSimilarity(models)
    rows: list[tuple[str, ...]] = []
    raw: dict[str, dict[str, list[float]]] = {}
    for sel in spec.selectors:
        scores: dict[str, list[float]] = {m: [] for m in models}
        for k in spec.seeds:
            f = artifacts / "maps" / f"{_safe(sel)}_{k}.png"
            if f.exists():
                for m, v in cnn.score(np.asarray(Image.open(f).convert("RGB")), ref).items():
                    scores[m].append(v)
        raw[_sel_name(sel)] = scores
        cells = []
        for m in models:
            vals = scores[m]
            share = 100 * float(np.mean(np.array(vals) >= SIMILAR_THRESHOLD)) if vals else 0.0
            cells.append("-" if not vals else f"{np.mean(vals):.1f} ({share:.0f} %)")
        rows.append((_sel_name(sel), *cells))
    atomic_write_text(artifacts / "cnn_similarity.json", json.dumps(raw, indent=1) + "\n")
    body = (
        "Cosine similarity x 100 of un-pooled ImageNet features, each finished map against the truth "
        f"drawn on the same grid; in brackets the share >= {SIMILAR_THRESHOLD:.0f} "
        "(the paper's 'similar').\n\n"
    )
    return "Map similarity (CNN features, the paper's measure)", body + _md_table(["selector", *models], rows)


def _seed_text(seeds: list[int]) -> str:
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(map(str, seeds))
