"""``out/compare.png`` (issue 27, M6): one meaning per line style, a style legend outside the
data, the degrades / breaks-down markers distinct from the max-error line, a short title."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from experiments.compare_result import ComparePoint, CompareResult  # noqa: E402
from experiments.conditions import FlightConditions  # noqa: E402
from experiments.figures import plot_compare  # noqa: E402

PAIRS = [("bee++", "cascaded"), ("bee++", "adaptive")]


def _result():
    pts = [ComparePoint(r, c, "infinity", lv, 0.5 * lv, 0.01 * lv * (1 + k), 0.03 * lv * (1 + k),
                        0.01 * lv, 0.1 * lv, 0.5 * (lv == 4.0) * k, 2)
           for k, (r, c) in enumerate(PAIRS) for lv in (1.0, 2.0, 4.0)]
    return CompareResult(points=pts, summaries=[], pairs=PAIRS, skipped=[], families=("infinity",),
                         seeds=(0, 1), conditions=FlightConditions(), factor=2.0,
                         baselines={p: (0.01, 0.03) for p in PAIRS},
                         breakdowns={(*PAIRS[0], "infinity"): None,
                                     (*PAIRS[1], "infinity"): 4.0},
                         degradations={(*PAIRS[0], "infinity"): 4.0,
                                       (*PAIRS[1], "infinity"): 2.0})


def test_styles_are_unambiguous_and_explained_outside_the_data():
    fig = plot_compare(_result())
    fig.canvas.draw()
    top = fig.axes[0]
    assert top.get_legend() is None  # no legend over the data
    labels = {t.get_text() for leg in fig.legends for t in leg.get_texts()}
    assert {"bee++ / cascaded", "bee++ / adaptive", "largest error", "degrades",
            "breaks down (>= 50 % crashes)", "degradation threshold"} <= labels
    assert any(t.startswith("mean RMS error") for t in labels)
    boxes = [ax.get_window_extent() for ax in fig.axes]
    for leg in fig.legends:
        lb = leg.get_window_extent()
        assert not any(lb.overlaps(b) for b in boxes)  # outside every panel
        assert lb.x0 >= 0 and lb.x1 <= fig.bbox.x1 and lb.y0 >= 0
    # every dotted line is a max-error curve: no vertical dotted markers mixed in
    lines = top.get_lines()
    dotted = [ln for ln in lines if ln.get_linestyle() == ":"]
    assert len(dotted) == len(PAIRS) and all(ln.get_marker() in ("", "None") for ln in dotted)
    solid = [ln for ln in lines if ln.get_linestyle() == "-"]
    assert len(solid) == len(PAIRS) and all(ln.get_marker() == "o" for ln in solid)
    marks = [ln.get_marker() for ln in lines if ln.get_linestyle() in ("None", "none", "")]
    assert sorted(marks) == ["X", "v", "v"]  # two pairs degrade, one breaks down
    title = fig._suptitle.get_text()
    assert "\n" not in title and len(title) <= 90
    tb = fig._suptitle.get_window_extent()
    assert not any(tb.overlaps(leg.get_window_extent()) for leg in fig.legends)
    # the pairs' entries come first, before any style entry, reading row by row
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"bee++ / cascaded", "bee++ / adaptive"} <= set(texts)
