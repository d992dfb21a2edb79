#!/usr/bin/env python3
"""The CLAD paper's curves as numbers, read from its PDF.

The paper (`CLAD-camera-ready.pdf` in rahulsiripurapu/CLAD-pytorch) draws its plots with
matplotlib's pgf backend: every curve is a vector path in the PDF, so its points are the paper's
own data (matplotlib's path simplification drops points the eye cannot see; the curves are the
5-seed means its captions describe, the shaded bands whatever the paper's code drew around them).
This script finds each panel (its clip rectangle and light-grey grid lines), maps page coordinates
to data through the tick labels at the grid lines, names each coloured curve by the legend entry
of its colour, and writes one CSV per figure, a row per curve and every 5th epoch (linear between the PDF's
points; the bands are drawn at every epoch, the mean curves simplified to ~100 points each):

    panel,curve,epoch,mean,band_low,band_high     (no band drawn: the last two empty)

Where a band is drawn, the mean column is its middle: the paper's bands are symmetric about their
curves (the script prints the largest gap between a curve and its band's middle), and the band
has every epoch.

    python3 scripts/peers/paper_figures.py CLAD-camera-ready.pdf docs/evidence/paper_figures

Needs `pypdf` (pip). A reference check, not part of the product.
"""

import csv
import os
import re
import sys

import pypdf

# (page index, XObject name, file stem, what the figure is) for the figures with curves over epochs.
FIGURES = [
    (2, "/Im2", "fig1_herf", "Fig. 1 (right): multi-task HERF on cheetah, the mean over its 25 tasks, 5 seeds"),
    (3, "/Im4", "fig3_finetune", "Fig. 3: fine-tuning on the running task, 5-seed averages, three envs"),
    (11, "/Im10", "fig9_retraining_vs_curriculum", "Fig. 9: discriminator-based return while retraining and in the curriculum"),
    (12, "/Im11", "fig10_herf_distilled_only", "Fig. 10 (appendix H): multi-task HERF with the distilled-only agent"),
    (14, "/Im12", "fig11_herf_single_tasks", "Fig. 11 (appendix J): six HERF tasks one at a time, 5-seed averages"),
]

GRID = (0.8, 0.8, 0.8)


def parse(stream):
    """Strokes (colour, clip, points), fills (colour, clip, points), texts (x, y, string)."""
    tokens = re.findall(r"\[(?:\([^)]*\)|[-\d.\s]+)*\]TJ|\S+", stream)
    state = {"RG": None, "rg": None, "clip": None}
    saved, nums, path, sub, td = [], [], [], None, (0.0, 0.0)
    strokes, fills, texts = [], [], []
    for t in tokens:
        try:
            nums.append(float(t))
            continue
        except ValueError:
            pass
        if t == "q":
            saved.append(dict(state))
        elif t == "Q":
            state = saved.pop()
        elif t in ("RG", "rg"):
            state[t] = tuple(nums[-3:])
        elif t == "m":
            sub = [(nums[-2], nums[-1])]
            path.append(sub)
        elif t in ("l", "c"):
            sub.append((nums[-2], nums[-1]))
        elif t == "re":
            x, y, w, h = nums[-4:]
            path.append([(x, y), (x + w, y), (x + w, y + h), (x, y + h)])
        elif t == "W":
            xs = [p[0] for p in path[-1]]
            ys = [p[1] for p in path[-1]]
            state["clip"] = (min(xs), min(ys), max(xs), max(ys))
        elif t == "n":
            path = []
        elif t == "S":
            strokes += [(state["RG"], state["clip"], s) for s in path]
            path = []
        elif t in ("f", "f*", "B", "b"):
            fills += [(state["rg"], state["clip"], s) for s in path]
            path = []
        elif t == "BT":
            td = (0.0, 0.0)
        elif t == "Td":  # relative to the line's start, which BT puts at the origin
            td = (td[0] + nums[-2], td[1] + nums[-1])
        elif t.endswith("TJ"):
            # A kerning of more than a fifth of an em between two strings is a word space.
            parts = re.findall(r"\(([^)]*)\)|(-?[\d.]+)", t)
            text = "".join(p if p else (" " if float(k) < -200 else "") for p, k in parts)
            # TeX's OT1 font: \000 is the minus sign, \014-\017 the ligatures fi, fl, ffi, ffl.
            for code, glyphs in (("000", "-"), ("014", "fi"), ("015", "fl"), ("016", "ffi"), ("017", "ffl")):
                text = text.replace("\\" + code, glyphs)
            texts.append((td[0], td[1], text))
        nums = []
    return strokes, fills, texts


def numbers(texts):
    """Tick labels as (x, y, value); a minus sign drawn as its own glyph joins the number after it."""
    out, i = [], 0
    while i < len(texts):
        x, y, s = texts[i]
        if s == "-" and i + 1 < len(texts) and abs(texts[i + 1][1] - y) < 0.5:
            s = "-" + texts[i + 1][2]
            i += 1
        try:
            out.append((x, y, float(s)))
        except ValueError:
            pass
        i += 1
    return out


def linear(ps, vs):
    (p0, v0), (p1, v1) = (ps[0], vs[0]), (ps[-1], vs[-1])
    return lambda p: v0 + (p - p0) / (p1 - p0) * (v1 - v0)


def panels(strokes, texts):
    """Each panel's clip rectangle, axis maps and title."""
    grid = {}
    for colour, clip, pts in strokes:
        if colour != GRID or not clip or len(pts) != 2:
            continue
        # A grid line spans its panel's clip rectangle (spines and legend frames do not).
        (x0, y0), (x1, y1) = pts
        cx0, cy0, cx1, cy1 = clip
        g = grid.setdefault(clip, {"v": set(), "h": set()})
        if abs(x0 - x1) < 1e-6 and abs(min(y0, y1) - cy0) < 0.5 and abs(max(y0, y1) - cy1) < 0.5:
            g["v"].add(round(x0, 4))
        elif abs(y0 - y1) < 1e-6 and abs(min(x0, x1) - cx0) < 0.5 and abs(max(x0, x1) - cx1) < 0.5:
            g["h"].add(round(y0, 4))
    ticks = numbers(texts)
    out = []
    for clip, g in sorted(grid.items()):
        if len(g["v"]) < 2 or len(g["h"]) < 2:
            continue
        cx0, cy0, cx1, cy1 = clip
        vx, hy = sorted(g["v"]), sorted(g["h"])
        below = sorted(t for t in ticks if cy0 - 25 < t[1] < cy0 - 5 and cx0 - 15 <= t[0] <= cx1 + 5)
        left = sorted((t for t in ticks if cx0 - 50 < t[0] < cx0 and cy0 - 8 <= t[1] <= cy1), key=lambda t: t[1])
        if len(below) != len(vx) or len(left) != len(hy):
            raise SystemExit(f"panel {clip}: {len(vx)} x grid lines, {len(below)} labels; {len(hy)} y, {len(left)}")
        title = [s for x, y, s in texts if cy1 < y < cy1 + 15 and cx0 <= x <= cx1]
        out.append({
            "clip": clip,
            "x": linear(vx, [t[2] for t in below]),
            "y": linear(hy, [t[2] for t in left]),
            "title": " ".join(title).strip() or "panel",
        })
    return out


def legend(strokes, texts):
    """Colour → legend label: each legend handle (a short two-point line) named by the text beside it."""
    names = {}
    labels = [t for t in texts if not re.fullmatch(r"-?[\d.]+|-", t[2])]
    for colour, clip, pts in strokes:
        if colour in (GRID, None) or len(pts) != 2 or colour in names:
            continue
        (x0, y0), (x1, y1) = pts
        if abs(y0 - y1) > 1e-6 or not 5 < x1 - x0 < 40:
            continue
        near = [t for t in labels if 0 < t[0] - x1 < 15 and abs(t[1] - y0) < 6]
        if near:
            names[colour] = min(near, key=lambda t: t[0] - x1)[2]
    return names


def within(clip, pts):
    x0, y0, x1, y1 = clip
    return all(x0 - 1 <= x <= x1 + 1 for x, _ in pts)


def curves(stream, figure):
    strokes, fills, texts = parse(stream)
    names = legend(strokes, texts)
    rows = []
    for panel in panels(strokes, texts):
        fx, fy = panel["x"], panel["y"]
        for colour, clip, pts in strokes:
            if clip == panel["clip"] and colour in names and len(pts) > 10:
                rows += [(figure, panel["title"], names[colour], "mean", fx(x), fy(y)) for x, y in pts]
        for colour, clip, pts in fills:
            if clip == panel["clip"] and colour in names and len(pts) > 10:
                # matplotlib's fill_between: the polygon starts at the second edge's first point,
                # runs along the first edge, steps to the second edge's last point and runs back.
                half = len(pts) // 2
                one, other = pts[1:half], pts[half + 1 :][::-1]
                if sum(y for _, y in one) < sum(y for _, y in other):
                    one, other = other, one
                for kind, edge in (("band_high", one), ("band_low", other)):
                    rows += [(figure, panel["title"], names[colour], kind, fx(x), fy(y)) for x, y in edge]
    return rows


def main():
    pdf, out_dir = sys.argv[1], sys.argv[2]
    reader = pypdf.PdfReader(pdf)
    os.makedirs(out_dir, exist_ok=True)
    for page, name, stem, what in FIGURES:
        stream = reader.pages[page]["/Resources"]["/XObject"][name].get_object().get_data().decode("latin1")
        lines = {}
        for _, panel, curve, kind, x, y in curves(stream, stem):
            lines.setdefault((panel, curve), {}).setdefault(kind, []).append((x, y))
        path = os.path.join(out_dir, stem + ".csv")
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["panel", "curve", "epoch", "mean", "band_low", "band_high"])
            for (panel, curve), kinds in lines.items():
                xs = [x for x, _ in kinds["mean"]]
                for epoch in range(round(min(xs)), round(max(xs)) + 1, 5):
                    if "band_low" in kinds:
                        low, high = at(kinds["band_low"], epoch), at(kinds["band_high"], epoch)
                        w.writerow([panel, curve, epoch, f"{(low + high) / 2:.1f}", f"{low:.1f}", f"{high:.1f}"])
                    else:
                        w.writerow([panel, curve, epoch, f"{at(kinds['mean'], epoch):.1f}", "", ""])
        gaps = [
            abs(at(k["mean"], e) - (at(k["band_low"], e) + at(k["band_high"], e)) / 2)
            for k in lines.values()
            if "band_low" in k
            for e in range(0, 1001, 5)
        ]
        gap = f"; curve vs its band's middle: at most {max(gaps):.1f}" if gaps else "; no bands"
        print(f"{path}: {what}: {len(lines)} curves{gap}")


def at(points, x):
    """The polyline through `points` at `x` (linear between points; the end value beyond them)."""
    pts = sorted(points)
    if x <= pts[0][0]:
        return pts[0][1]
    for (x0, y0), (x1, y1) in zip(pts, pts[1:]):
        if x0 <= x <= x1:
            return y1 if x1 == x0 else y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return pts[-1][1]


if __name__ == "__main__":
    main()
