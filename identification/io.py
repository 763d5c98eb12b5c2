"""File-level entry points of the identification stage: recordings in, ``models.json`` out."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from .errors import ConfigError, DesignerError, DimensionError
from .estimators import choose_estimator
from .identify import IdentifiedModel, _t, identify
from .operating_point import estimate_operating_point
from .order import check_grid, check_orders, select_common_order
from .recording import check_recordings, load_recording

__all__ = ["identify_recordings", "models_document", "TOOL_NAME"]

TOOL_NAME = "robust-designer"


def identify_recordings(
    paths: Sequence,
    *,
    validation: Sequence | None = None,
    names: Sequence[str] | None = None,
    columns: dict | None = None,
    orders: tuple = (None, None, None),
    options: dict | None = None,
) -> list[IdentifiedModel]:
    """Read every recording (and its validation recording), then identify each.

    All files are read and checked (each one, then across them:
    :func:`~identification.recording.check_recordings` resamples to one sample time or refuses,
    and refuses swapped input/output columns), and the order grid (or the fixed orders) checked against
    every recording's length and the work budget, before any fit, so a bad input fails fast and
    nothing is half-done. ``columns`` holds ``time_col``, ``input_col``, ``output_col``, ``dt``
    for :func:`~identification.recording.load_recording`, and optionally ``reference_col``: the
    column of a recorded reference (set point or dither of a closed-loop experiment), read with
    u and y from every estimation recording (one pass per file) for the closed-loop estimators
    (``two_stage``); a recording with a reference cannot be resampled to a common rate and is
    refused. The validation recordings' reference is not read (the held-out scores use u and y
    only), so they need not carry the column. ``options`` the keyword options of
    :func:`~identification.identify.identify`.

    The estimator (``options["estimator"]``, default ``"auto"``) is chosen once for all
    recordings (:func:`~identification.estimators.choose_estimator`: feedback test, structure
    of the B/F estimators, comparison on held-out data) and written to every model
    (``models[i].estimator``, ``models[i].closed_loop``).

    When the orders are not fixed, one structure is selected for all recordings
    (:func:`~identification.order.select_common_order`: the sum of the per-recording criteria
    over the common grid, each on its own data, among the structures containing every
    recording's own best) and every recording is fitted with it; each model keeps its own
    ranked table (``models[i].order_selection``) and :func:`models_document` writes the joint
    table (``order_selection``).
    """
    columns = dict(columns or {})
    options = dict(options or {})
    reference_col = columns.pop("reference_col", None)
    estimator = options.pop("estimator", None) or "auto"
    if validation is not None and len(validation) != len(paths):
        raise ConfigError(
            f"{len(validation)} validation recording(s) for {len(paths)} recording(s): "
            "give one per estimation recording"
        )
    if names is not None and len(names) != len(paths):
        raise ConfigError(f"{len(names)} name(s) for {len(paths)} recording(s)")
    na, nb, nk = orders
    fixed = [v is not None for v in (na, nb, nk)]
    if any(fixed) and not all(fixed):
        raise ConfigError("identification.na/nb/nk: give all three to fix the ARX structure, or none "
                          "of them")
    # each file read once: time, u, y and the reference together
    recs = [load_recording(p, **columns, reference_col=reference_col) for p in paths]
    labels = list(names) if names is not None else [r.name for r in recs]
    dupes = sorted({n for n in labels if labels.count(n) > 1})
    if dupes:
        raise ConfigError(f"recordings must have distinct names, got {', '.join(map(repr, dupes))} twice")
    # the validation recordings' reference is not read: the held-out scores use u and y only
    vals = [load_recording(p, **columns) for p in validation] if validation else [None] * len(recs)
    # one sample time (a recording with a reference is refused rather than resampled), columns
    # the right way round
    recs, vals = check_recordings(recs, vals)
    refs = None if reference_col is None else [r.reference for r in recs]
    method = options.get("operating_point") or "offset"
    ops = [estimate_operating_point(_t(r, method), r.u, r.y, method=method) for r in recs]
    offset = ops[0].estimates_offset
    grid = {k: options[k] for k in ("na_max", "nb_max", "nk_max") if options.get(k) is not None}
    if not all(fixed) and "nk_max" not in grid:  # derived: from the delays the data support
        from .delay import delay_grid

        # closed loop (a reference, or feedback detected): nk = 0 is the controller's reaction
        nk_min, grid["nk_max"], rule, _ = delay_grid(recs, feedback=_closed_loop(recs, reference_col))
        if nk_min <= grid["nk_max"]:
            grid["nk_min"] = nk_min
        notes_nk = f"identification.nk_min = {grid.get('nk_min', 0)}, nk_max = {grid['nk_max']}: {rule}"
    else:
        notes_nk = None
    # bounded work: every recording is checked against the grid / orders before any fit
    for r in recs:
        if all(fixed):
            check_orders(r.n_samples, na=na, nb=nb, nk=nk, offset=offset, label=r.label)
        else:
            check_grid(r.n_samples, na_max=grid.get("na_max", 10), nb_max=grid.get("nb_max", 10),
                       nk_max=grid.get("nk_max", 3), nk_min=grid.get("nk_min", 0), offset=offset,
                       label=r.label)
    datasets = []
    val_sets = []
    for r, v, op in zip(recs, vals, ops, strict=True):
        u, y = op.remove(_t(r, op.method), r.u, r.y)
        datasets.append((u, y, r.dt))
        val_sets.append((None, None) if v is None else op.remove(_t(v, op.method), v.u, v.y))
    joint = None
    if all(fixed):
        proposal = (na, nb, nk)
    else:
        criterion = options.get("criterion") or "bic"
        try:
            joint = select_common_order(
                datasets, labels=labels, criterion=criterion, estimate_offset=offset,
                validation=val_sets if any(v is not None for v in vals) else None, **grid)
        except DesignerError as exc:
            raise _named(exc, recs, labels) from None
        if notes_nk is not None:
            joint = replace(joint, grid_rule=notes_nk)
        proposal = joint.selected
    try:
        choice = choose_estimator(
            datasets, proposal=proposal, requested=estimator, estimate_offset=offset,
            validation=val_sets if all(v is not None for v in vals) else None, references=refs,
            fixed_structure=all(fixed), na_max=grid.get("na_max", 10), nb_max=grid.get("nb_max", 10),
            labels=labels)
    except DesignerError as exc:
        raise _named(exc, recs, labels) from None
    del datasets, val_sets
    na, nb, nk = proposal
    opts = {k: v for k, v in options.items() if k not in ("na_max", "nb_max", "nk_max", "criterion")}
    searches = joint.searches if joint is not None else [None] * len(recs)
    return [identify(r, na=na, nb=nb, nk=nk, validation=v, name=n, order_search=s, joint=joint,
                     estimator=estimator, reference=None if refs is None else refs[i], choice=choice,
                     choice_index=i, **opts)
            for i, (r, v, n, s) in enumerate(zip(recs, vals, labels, searches, strict=True))]


def _closed_loop(recs, reference_col) -> list[bool]:
    """Per recording: closed loop (a reference column read, or feedback detected by
    :func:`~identification.feedback.detect_feedback` with ``nk = 1`` or ``0``)."""
    from .feedback import detect_feedback

    out = []
    for r in recs:
        if reference_col is not None and getattr(r, "reference", None) is not None:
            out.append(True)
            continue
        hit = False
        for nk in (1, 0):  # nk = 0 too: the choice's own test runs at the order search's nk
            try:
                hit = hit or bool(detect_feedback(r.u, r.y, dt=r.dt, nk=nk).detected)
            except DesignerError:
                pass
        out.append(hit)
    return out


def _named(exc, recs, labels):
    """The error with the recordings named when its message names none."""
    msg = str(exc)
    if not any(r.label in msg or f"'{n}'" in msg for r, n in zip(recs, labels, strict=True)):
        msg = f"{', '.join(r.label for r in recs)}: {msg}"
    return type(exc)(msg)


def models_document(models: Sequence[IdentifiedModel], *, uncertainty: Sequence | None = None) -> dict:
    """The ``models.json`` document (without ``schema_version``, added by the writer).

    ``uncertainty`` (one :class:`~identification.uncertainty.UncertaintyBound` per model, e.g.
    of the reduced control models) is written as ``models[i].uncertainty``; by default each
    model's own bound (the identified model as the control model: covariance and
    non-parametric terms only).

    ``models[i].delay_interval`` is the interval of input delays (ARX ``nk``, samples) that the
    model's recording supports, :func:`~identification.delay.delay_interval` (``nk_low``,
    ``nk_high``, ``method``, ``rule``, ``loss_argmin``; the same scan that bounds the order
    search), beside the delay the model uses (``models[i].arx.nk``); None when the recording
    is too short to scan.
    """
    from importlib.metadata import PackageNotFoundError, version

    try:
        tool_version = version(TOOL_NAME)
    except PackageNotFoundError:  # running from a source tree
        tool_version = "unknown"
    from .uncertainty import uncertainty_bounds

    bounds = uncertainty_bounds(models) if uncertainty is None else list(uncertainty)
    if len(bounds) != len(models):
        raise DimensionError(f"models document: {len(bounds)} uncertainty bound(s) for {len(models)} "
                             "model(s)")
    from .delay import delay_interval

    def interval(m):
        # the closed-loop consistent scan of the estimator choice when it made one
        if isinstance(m.estimator, dict) and "delay_interval" in m.estimator:
            return m.estimator["delay_interval"]
        r = m.recording
        closed = bool(isinstance(m.closed_loop, dict) and m.closed_loop.get("detected")) \
            or getattr(r, "reference", None) is not None
        est = delay_interval(r.u, r.y, dt=r.dt, feedback=closed)
        return None if est is None else est.to_dict()

    doc = {"tool": {"name": TOOL_NAME, "version": tool_version},
           "models": [{**m.to_dict(), "uncertainty": b.to_dict(), "delay_interval": interval(m)}
                      for m, b in zip(models, bounds, strict=True)]}
    joints = [m.joint for m in models if m.joint is not None]
    if joints:
        doc["order_selection"] = joints[0].to_dict()
    return doc
