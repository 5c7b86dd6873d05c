"""The paper's Table I (Chun et al., L-NDF, ICRA 2023) and its layout.

Columns are (task, test class); values are success fractions for grasp (G), place (P) and
overall (O), per pose kind and method. Handle-grasp columns have no place step.
"""

from __future__ import annotations

COLUMNS: list[tuple[str, str, str]] = [
    ("mug_rack", "mug", "Mug→Mug"),
    ("mug_rack", "bowl_handle", "Mug→Bowl*"),
    ("mug_rack", "bottle_handle", "Mug→Bottle*"),
    ("bowl_shelf", "bowl", "Bowl→Bowl"),
    ("bowl_shelf", "bowl_handle", "Bowl→Bowl*"),
    ("bowl_shelf", "mug", "Bowl→Mug"),
    ("bottle_shelf", "bottle", "Bottle→Bottle"),
    ("bottle_shelf", "bottle_handle", "Bottle→Bottle*"),
    ("handle_grasp", "mug", "Handle→Mug"),
    ("handle_grasp", "bowl_handle", "Handle→Bowl*"),
    ("handle_grasp", "bottle_handle", "Handle→Bottle*"),
    ("handle_grasp", "bowl", "Handle→Bowl"),
]
METHOD_LABELS = {"geom": "Geom", "ndf": "NDF", "lndf": "L-NDF", "elndf": "E-L-NDF"}
PAPER_ROW = {"geom": "geom", "ndf": "ndf", "lndf": "lndf", "elndf": "lndf"}
"""The paper's row each method is compared with: E-L-NDF, our L-NDF variant, against L-NDF."""

_N = None
PAPER: dict[str, dict[str, dict[str, list[float | None]]]] = {
    "upright": {
        "geom": {"G": [0.945, 0.245, 0.170, 0.670, 0.605, 0.305, 0.675, 0.605, 0.350, 0.375, 0.510, 0.215],
                 "P": [0.360, 0.455, 0.330, 0.890, 0.870, 0.625, 0.875, 0.885, _N, _N, _N, _N],
                 "O": [0.335, 0.160, 0.060, 0.590, 0.530, 0.205, 0.625, 0.545, 0.350, 0.375, 0.510, 0.215]},
        "ndf": {"G": [1.000, 0.615, 0.010, 0.925, 0.725, 0.265, 0.805, 0.695, 0.805, 0.305, 0.235, 0.000],
                "P": [0.925, 0.620, 0.225, 0.910, 0.730, 0.145, 0.935, 0.870, _N, _N, _N, _N],
                "O": [0.925, 0.450, 0.000, 0.885, 0.670, 0.125, 0.805, 0.665, 0.805, 0.305, 0.235, 0.000]},
        "lndf": {"G": [1.000, 0.950, 0.160, 0.990, 0.985, 0.970, 0.875, 0.760, 0.980, 0.730, 0.915, 0.190],
                 "P": [0.995, 0.830, 0.900, 0.990, 0.990, 0.865, 0.975, 0.670, _N, _N, _N, _N],
                 "O": [0.995, 0.800, 0.135, 0.985, 0.975, 0.845, 0.850, 0.590, 0.980, 0.730, 0.915, 0.190]},
    },
    "arbitrary": {
        "geom": {"G": [0.570, 0.170, 0.150, 0.730, 0.690, 0.555, 0.660, 0.570, 0.345, 0.420, 0.440, 0.250],
                 "P": [0.345, 0.380, 0.330, 0.905, 0.880, 0.665, 0.850, 0.860, _N, _N, _N, _N],
                 "O": [0.215, 0.075, 0.065, 0.665, 0.615, 0.400, 0.600, 0.525, 0.345, 0.420, 0.440, 0.250]},
        "ndf": {"G": [0.900, 0.460, 0.045, 0.675, 0.575, 0.150, 0.575, 0.385, 0.555, 0.105, 0.190, 0.070],
                "P": [0.735, 0.370, 0.235, 0.840, 0.800, 0.565, 0.955, 0.955, _N, _N, _N, _N],
                "O": [0.655, 0.250, 0.010, 0.655, 0.565, 0.120, 0.570, 0.365, 0.555, 0.105, 0.190, 0.070]},
        "lndf": {"G": [0.770, 0.755, 0.110, 0.910, 0.960, 0.880, 0.790, 0.720, 0.930, 0.540, 0.815, 0.130],
                 "P": [0.960, 0.635, 0.850, 0.985, 0.940, 0.885, 0.970, 0.820, _N, _N, _N, _N],
                 "O": [0.735, 0.470, 0.095, 0.905, 0.820, 0.795, 0.775, 0.635, 0.930, 0.540, 0.815, 0.130]},
    },
}


def paper_value(pose: str, method: str, metric: str, task: str, test_class: str) -> float | None:
    for i, (t, c, _) in enumerate(COLUMNS):
        if (t, c) == (task, test_class):
            return PAPER[pose][PAPER_ROW[method]][metric][i]
    return None


def _cell(ours: float | None, paper: float | None) -> str:
    if ours is None and paper is None:
        return "–"
    o = "·" if ours is None else f"{ours:.3f}"
    p = "–" if paper is None else f"{paper:.3f}"
    return f"{o} ({p})"


def render_table(summaries: list[dict], poses=("upright", "arbitrary"), methods=("geom", "ndf", "lndf")) -> str:
    """Markdown in the paper's Table I layout: one table per pose kind, rows method x metric (G,
    P, O, and O lax: overall with the reference's place test, against the paper's O) and the
    trial count n, columns the 12 task/class pairs; each cell "ours (paper)", "·" where we have
    no run. A method run with collision clearance is labelled so."""
    index = {(s["pose"], s["method"], s["task"], s["test_class"]): s for s in summaries}
    cleared = {s["method"] for s in summaries if s.get("clearance")}
    label = {m: METHOD_LABELS[m] + (" + clearance" if m in cleared else "") for m in methods}
    out = []
    for pose in poses:
        out.append(f"### {pose.capitalize()} pose\n")
        out.append("| method | metric | " + " | ".join(label for _, _, label in COLUMNS) + " |")
        out.append("|---|---|" + "---|" * len(COLUMNS))
        for method in methods:
            for metric, key, paper_metric in (("G", "grasp", "G"), ("P", "place", "P"), ("O", "overall", "O"),
                                              ("O lax", "overall_lax", "O")):
                cells = []
                for i, (task, cls, _) in enumerate(COLUMNS):
                    s = index.get((pose, method, task, cls))
                    ours = None if s is None else s.get(key)
                    cells.append(_cell(ours, PAPER[pose][PAPER_ROW[method]][paper_metric][i]))
                out.append(f"| {label[method]} | {metric} | " + " | ".join(cells) + " |")
            counts = [index.get((pose, method, task, cls), {}).get("trials") for task, cls, _ in COLUMNS]
            out.append(f"| {label[method]} | n | " + " | ".join("·" if n is None else str(n) for n in counts) + " |")
        out.append("")
    out.append("Cells: our success rate (the paper's in parentheses); n = our trials in the column (the paper's: 200); "
               "· = not run yet, – = no place step. O lax: overall with the reference's place test, the one the "
               "paper's rates were measured with (the object touches the support, the rack's peg or the shelf, with at "
               "most 20 N after settling; touching the table, drifting or tilting is not checked), where O uses our strict one.")
    return "\n".join(out)
