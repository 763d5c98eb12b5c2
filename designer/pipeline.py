"""``designer design``: recordings → models → certified LMI controller + RFL design →
closed-loop validation → artifacts → report.

:func:`run_design` computes everything in memory (no file is touched); :func:`write_design`
then writes all artifacts into a staging folder inside the output folder, renders the
report there, and moves each file into place with an atomic rename — a failed run leaves the
previous good artifacts untouched and no partial file.
"""

from __future__ import annotations

import datetime as _dt
import shutil
import sys
import tempfile
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from identification.errors import ConfigError, DesignerWarning
from identification.identify import IdentifiedModel
from identification.io import identify_recordings, models_document

from .config import DesignConfig

__all__ = ["DesignResult", "run_design", "write_design", "progress_display", "THESIS_RFL", "ARTIFACTS"]

ARTIFACTS = ("models.json", "synthesis.json", "gains.json", "validation.json", "report.html")

#: The thesis's own RFL design (section 5.7.2): r = 3, poles −8, −10, −12, the recursive
#: observer gains of eq. 5.7.2 in the thesis's order λ1 (sign term) … λ4 (outermost), and
#: b0 = C A² B (the third Markov parameter) of the nominal model.
THESIS_RFL = {"relative_degree": 3, "poles": (-8.0, -10.0, -12.0), "lambda": (10.0, 20.0, 40.0, 10.0)}

PLANT_BASIS = {
    "description": (
        "controllable canonical (phase-variable) form of each identified continuous model: "
        "x1 = zeta, x2 = zeta', ..., xn = zeta^(n-1) with A(s) zeta = u (the partial state); "
        "A = companion matrix with last row -[alpha0 .. alpha_{n-1}], B = e_n, "
        "C = [beta_k - beta_n alpha_k], D = beta_n; the LMI state feedback u = K x and its "
        "observer use this basis"),
    "units": {"u": "V", "y": "model output unit (deg for the platform)", "time": "s"},
}


@dataclass(frozen=True)
class DesignResult:
    """Everything a design run produced, as in-memory documents (see ``write_design``)."""

    models: tuple[IdentifiedModel, ...]
    models_doc: dict
    synthesis_doc: dict
    gains_doc: dict
    validation_doc: dict
    certified: bool
    timings: dict
    warnings: tuple[str, ...] = field(default=())
    name: str = "design"


#: Stages of a full run (4 computing stages in run_design, 2 writing stages in write_design).
STAGES = 6


def progress_display(*, enabled: bool = True, stream=None) -> _Progress:
    """A stage-by-stage progress display on stderr, shared by run_design and write_design."""
    return _Progress(STAGES, stream=stream, enabled=enabled)


class _Progress:
    """Stage lines on stderr: ``[2/6] LMI synthesis ... 1.23 s``."""

    def __init__(self, total: int, stream=None, enabled: bool = True):
        self.total, self.i, self.stream, self.enabled = total, 0, stream or sys.stderr, enabled
        self.timings: dict[str, float] = {}

    def _print(self, text: str, end: str = "\n") -> None:
        if self.enabled:
            print(text, end=end, flush=True, file=self.stream)

    @contextmanager
    def stage(self, name: str):
        """Context manager timing one stage (``timings[name]`` in s)."""
        self.i += 1
        self._print(f"[{self.i}/{self.total}] {name} ...", end="")
        t0 = time.perf_counter()
        try:
            yield
        except BaseException:
            self._print(" failed")
            raise
        finally:
            self.timings[name] = time.perf_counter() - t0
        self._print(f" {self.timings[name]:.2f} s")


def _polytope(models, cfg: DesignConfig):
    from .lmi.polytope import Polytope

    orders = [m.canonical.nstates for m in models]
    if len(set(orders)) != 1:
        desc = ", ".join(f"{m.name}: {n}" for m, n in zip(models, orders, strict=True))
        raise ConfigError(
            f"identified models have different orders ({desc}); a polytope needs one common "
            "state dimension: fix identification.na/nb/nk in the config")
    # basis="canonical": gains.json's plant_basis (PLANT_BASIS) describes the canonical state;
    # the library default is now the balanced common basis (Polytope.basis_info describes it)
    return Polytope.from_models([m.continuous for m in models], labels=[m.name for m in models],
                                rho=cfg.get("polytope.rho"), state_weight=cfg.get("polytope.state_weight"),
                                basis="canonical")


def _lmi(poly, cfg: DesignConfig):
    from .lmi.regions import Region
    from .lmi.synthesis import Objective, synthesize_observer, synthesize_polytope

    region = Region.from_spec(cfg.section("lmi.region"), source="config: key 'lmi.region'")
    objective = Objective.from_spec(cfg.section("lmi.objective"), has_h2=poly.has_h2)
    res = synthesize_polytope(poly, region=region, objective=objective, solver=cfg.get("lmi.solver"))
    obs_region = Region.from_spec(cfg.section("lmi.observer"), source="config: key 'lmi.observer'",
                                  defaults={})
    obs = synthesize_observer(poly, region=obs_region, solver=cfg.get("lmi.solver"))
    return res, obs


def _nominal_model(poly):
    """Observer model: the centre of the polytope (mean of the vertex matrices)."""
    A = np.mean([v.A for v in poly.vertices], axis=0)
    B = np.mean([v.B2 for v in poly.vertices], axis=0)
    C = np.mean([v.measurement for v in poly.vertices], axis=0)
    D = np.mean([v.D12 for v in poly.vertices], axis=0)
    return A, B, C, D


def _lmi_section(res, obs, poly, dt):
    from .runtime import lmi_observer_zoh

    A, B, C, D = _nominal_model(poly)
    section = {"certified": False, "status": res.status, "observer_status": obs.status,
               "K": None if res.K is None else res.K, "bounds": dict(res.bounds)}
    if res.K is not None and obs.L is not None:
        Phi, Gamma = lmi_observer_zoh(A, B, C, D, obs.L, dt, input_memory=True)
        section["observer"] = {"L": obs.L, "A": A, "B": B, "C": C, "D": D, "Phi": Phi,
                               "Gamma": Gamma, "discretization": "zoh", "input_memory": True,
                               "model": "centre of the polytope (mean of the vertex matrices)"}
    return section


def _sampled_loop_radius(plants, gains: dict, dt: float) -> np.ndarray:
    """Spectral radius of the sampled LMI output-feedback loop (no saturation), per plant.

    The controller is the deployable one (:class:`designer.runtime.Controller` built from
    ``gains``), with the runtime's timing: ``u[k] = K x̂[k]``, then the sample
    ``e[k] = C x[k] + D u[k−1]`` advances ``x̂[k+1] = Φ x̂[k] + Γ [u[k]; e[k]]``; the plant is
    ZOH-discretized. Loop state ``[x; x̂; u[k−1]]``.
    """
    from .runtime import Controller
    from .simulation.plants import zoh_batch

    p = Controller.from_dict(gains, kind="lmi").params
    K = p["K"].reshape(1, -1)
    Phi, G = p["Phi"], p["Gamma"]
    Gu, Ge = G[:, :1], G[:, 1:]
    m = Phi.shape[0]
    Ads, Bds = zoh_batch(plants.A, plants.B, dt)
    radii = []
    for Ad, Bd, C, D in zip(Ads, Bds, plants.C, plants.D, strict=True):
        n = Ad.shape[0]
        M = np.block([
            [Ad, Bd @ K, np.zeros((n, 1))],
            [Ge @ C, Phi + Gu @ K, Ge @ D],
            [np.zeros((1, n)), K, np.zeros((1, 1))],
        ])
        assert M.shape == (n + m + 1, n + m + 1)
        radii.append(float(np.max(np.abs(np.linalg.eigvals(M)))))
    return np.array(radii)


def _rfl_design(models, cfg: DesignConfig):
    from .control.laws import chain_gains, choose_relative_degree, rfl_section

    names = [m.name for m in models]
    band = tuple(cfg.get("rfl.band"))
    nominal = cfg.get("rfl.nominal")
    nominal_idx = names.index(nominal) if nominal is not None else None
    choice = choose_relative_degree([m.continuous for m in models], band=band, nominal=nominal_idx,
                                    names=names, warn=False)
    r = choice.r if cfg.get("rfl.relative_degree") == "auto" else int(cfg.get("rfl.relative_degree"))
    b0s = np.array([res.fit(r).b0 for res in choice.fits])  # fitted b0 of every model at r
    if cfg.get("rfl.b0") == "auto":
        b0 = float(b0s[nominal_idx]) if nominal_idx is not None else float(np.median(b0s))
    else:
        b0 = float(cfg.get("rfl.b0"))
    poles = cfg.get("rfl.poles")[:r]
    k = chain_gains(poles)
    order = cfg.get("rfl.observer_order") or r + 1
    section = rfl_section(relative_degree=r, b0=b0, k=k, order=order, L=cfg.get("rfl.lipschitz"),
                          substeps=cfg.get("rfl.substeps"))
    section["poles"] = list(poles)
    section["band"] = list(band)
    section["chain_fit"] = [
        {"model": name, "r": f.r, "b0": f.b0, "fit_percent": f.fit_percent}
        for name, res in zip(names, choice.fits, strict=True) for f in res.fits]
    section["b0_per_model"] = b0s.tolist()
    section["selection"] = "auto" if cfg.get("rfl.relative_degree") == "auto" else "config"
    return section, choice


def _thesis_rfl_section(models, cfg: DesignConfig, nominal_idx: int):
    from .control.laws import chain_gains, rfl_section

    m = models[nominal_idx].continuous
    b0 = float((m.C @ m.A @ m.A @ m.B).item())
    sec = rfl_section(relative_degree=THESIS_RFL["relative_degree"], b0=b0,
                      k=chain_gains(THESIS_RFL["poles"]), order=3, L=cfg.get("rfl.lipschitz"),
                      lambdas=THESIS_RFL["lambda"], lambda_form="recursive",
                      substeps=cfg.get("rfl.substeps"))
    sec["poles"] = list(THESIS_RFL["poles"])
    sec["b0_source"] = f"C A^2 B of model '{models[nominal_idx].name}' (thesis section 5.7.2)"
    return sec


def _assumption_checks(models, choice, rfl, radii, dt):
    checks = []
    for m in models:
        an = m.analysis
        rhp = an.zeros[an.zeros.real >= 0]
        checks.append({"check": "minimum phase", "model": m.name, "ok": bool(an.minimum_phase),
                       "detail": "no zeros in the closed right half-plane" if an.minimum_phase else
                       "zeros at " + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in rhp) + " rad/s"})
    r = rfl["relative_degree"]
    for name, res, b0m in zip([m.name for m in models], choice.fits, rfl["b0_per_model"], strict=True):
        f = res.fit(r)
        checks.append({"check": f"chain fit y^({r}) = f + b0 u", "model": name,
                       "ok": bool(f.fit_percent >= 65.0),
                       "detail": f"fit {f.fit_percent:.1f} % over {rfl['band'][0]:g}-{rfl['band'][1]:g} "
                                 f"rad/s, b0 = {b0m:.4g}"})
        same_sign = np.sign(b0m) == np.sign(rfl["b0"])
        ratio = b0m / rfl["b0"]
        checks.append({"check": "b0 sign and ratio", "model": name,
                       "ok": bool(same_sign and 0 < ratio < 2),
                       "detail": f"b/b0 = {ratio:.3g} (RFL needs the same sign and roughly 0 < b/b0 < 2)"})
    checks.append({"check": "HOSM observer Lipschitz constant", "model": "all", "ok": True,
                   "detail": f"L = {rfl['observer']['L']:g} (config rfl.lipschitz), observer order "
                             f"{rfl['observer']['order']}, {rfl['observer']['discretization']} "
                             "discretization"})
    if radii is not None:
        worst = float(radii.max())
        checks.append({"check": "sampled LMI output-feedback loop stable (linear, no saturation)",
                       "model": f"{len(radii)} plants (vertices + interior)", "ok": bool(worst < 1.0),
                       "detail": f"max spectral radius {worst:.5f} of the sampled loop at dt = {dt:g} s"})
    return checks


def _identify(cfg: DesignConfig):
    entries = cfg.recordings
    with_val = [e.validation is not None for e in entries]
    notes = []
    if any(with_val) and not all(with_val):
        notes.append("validation recordings are given for some operating conditions only; "
                     "they were ignored (give one for every recording)")
    models = identify_recordings(
        [e.path for e in entries],
        validation=[e.validation for e in entries] if all(with_val) else None,
        names=[e.name for e in entries],
        columns=dict(time_col=cfg.get("columns.time"), input_col=cfg.get("columns.input"),
                     output_col=cfg.get("columns.output"), dt=cfg.get("columns.dt")),
        orders=tuple(cfg.get(f"identification.{k}") for k in ("na", "nb", "nk")),
        options={k: cfg.get(f"identification.{k}") for k in
                 ("operating_point", "estimator", "criterion", "na_max", "nb_max", "nk_max",
                  "prewarp")},
    )
    return models, notes


def _controllers(gains: dict, rfl: dict, thesis: dict | None):
    """(name, kind, gains document, description) of every controller to validate."""
    out = []
    if "observer" in gains["lmi"]:
        out.append(("lmi", "lmi", gains,
                    "LMI state feedback (mixed H2/Hinf + pole region) with the robust Luenberger observer"))
    poles = ", ".join(f"{p:g}" for p in rfl["poles"])
    out.append(("rfl", "rfl", gains,
                f"RFL, r = {rfl['relative_degree']}, b0 = {rfl['b0']:.4g}, poles {poles}, HOSM observer"))
    if thesis is not None:
        out.append(("rfl_thesis", "rfl", {**gains, "rfl": thesis},
                    "thesis section 5.7.2: RFL r = 3, b0 = C A^2 B, poles -8, -10, -12, "
                    "observer gains of eq. 5.7.2"))
    return out


def _scenarios(cfg: DesignConfig):
    from .simulation.scenarios import default_scenarios

    keys = ("step_amplitude", "step_duration_s", "sine_amplitude", "sine_frequency_hz",
            "sine_duration_s", "noise_std")
    return default_scenarios(**{k: cfg.get(f"validation.{k}") for k in keys})


def run_design(cfg: DesignConfig, *, progress: _Progress | None = None) -> DesignResult:
    """Run the whole pipeline in memory. See the module docstring.

    ``progress`` (from :func:`progress_display`) prints one line per stage; None is silent.
    """
    from .simulation.scenarios import interior_plants, run_validation_suite

    prog = progress or _Progress(STAGES, enabled=False)
    dt = cfg.get("controller.dt")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DesignerWarning)
        with prog.stage("identification"):
            models, notes = _identify(cfg)
        with prog.stage("LMI synthesis (state feedback + observer) and certification"):
            poly = _polytope(models, cfg)
            res, obs = _lmi(poly, cfg)
            lmi_section = _lmi_section(res, obs, poly, dt)
        with prog.stage("robust feedback linearization design"):
            rfl, choice = _rfl_design(models, cfg)
            names = [m.name for m in models]
            nominal = cfg.get("rfl.nominal")
            nominal_idx = names.index(nominal) if nominal else 0
            thesis = _thesis_rfl_section(models, cfg, nominal_idx) if cfg.get("rfl.compare_thesis") else None
        with prog.stage("closed-loop validation"):
            plants = interior_plants([(v.A, v.B2, v.measurement, v.D12) for v in poly.vertices],
                                     poly.labels, count=cfg.get("validation.interior_points"),
                                     seed=cfg.get("validation.seed"))
            actuator = {"u_min": cfg.get("controller.u_min"), "u_max": cfg.get("controller.u_max")}
            gains = {"dt": dt, "actuator": actuator, "plant_basis": PLANT_BASIS, "lmi": lmi_section,
                     "rfl": rfl}
            radii = None
            if "observer" in lmi_section:
                radii = _sampled_loop_radius(plants, gains, dt)
                lmi_section["sampled_loop"] = {
                    "max_spectral_radius": float(radii.max()), "plants": len(radii),
                    "unstable_plants": [lab for lab, r in zip(plants.labels, radii, strict=True) if r >= 1.0],
                    "stable": bool(radii.max() < 1.0)}
                lmi_section["certified"] = bool(res.status == "certified" and obs.certified
                                                and radii.max() < 1.0)
            validation = run_validation_suite(plants, _controllers(gains, rfl, thesis), _scenarios(cfg),
                                              seed=cfg.get("validation.seed"))
            validation["assumptions"] = _assumption_checks(models, choice, rfl, radii, dt)
            if thesis is not None:
                validation["thesis_rfl"] = thesis
            validation["verdict"] = _verdict(validation)
    found = [str(w.message) for w in caught if issubclass(w.category, DesignerWarning)]
    found += list(res.warnings) + notes + [f"RFL: {w}" for w in choice.warnings]
    found += _saturation_warnings(validation["summary"])
    if not lmi_section["certified"]:
        loop = lmi_section.get("sampled_loop")
        found.append(f"LMI design is not certified (synthesis: {res.status}, observer: {obs.status}"
                     + ("" if loop is None else ", sampled output-feedback loop: max spectral radius "
                        f"{loop['max_spectral_radius']:.4f} on {len(loop['unstable_plants'])} of "
                        f"{loop['plants']} plants >= 1") + ")")
    validation["warnings"] = list(dict.fromkeys(found))
    synthesis_doc = res.to_dict()
    synthesis_doc["observer"] = obs.to_dict()
    gains["provenance"] = _provenance(cfg, models)
    return DesignResult(models=tuple(models), models_doc=models_document(models), synthesis_doc=synthesis_doc,
                        gains_doc=gains, validation_doc=validation, certified=bool(lmi_section["certified"]),
                        timings=prog.timings, warnings=tuple(validation["warnings"]), name=cfg.get("name"))


#: Median fraction of saturated samples above which a controller is reported as saturating.
SATURATION_WARN = 0.5


def _saturation_warnings(summary) -> list[str]:
    out = []
    for row in summary:
        sat = (row.get("saturated_fraction") or {}).get("median")
        if sat is not None and sat > SATURATION_WARN:
            out.append(f"controller '{row['controller']}' holds the actuator at its limit in "
                       f"{100 * sat:.0f} % of the samples of scenario '{row['scenario']}' (median "
                       "over the plants): it is not operating as a linear design")
    return out


def _verdict(validation: dict) -> dict:
    out = {}
    for row in validation["summary"]:
        c = out.setdefault(row["controller"], {"diverged": 0, "runs": 0})
        c["diverged"] += row["diverged_count"]
        c["runs"] += row["runs"]
    for c in out.values():
        c["ok"] = c["diverged"] == 0
    return out


def _provenance(cfg: DesignConfig, models) -> dict:
    from . import __version__

    return {
        "tool": "robust-designer",
        "tool_version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "config_path": None if cfg.source is None else str(cfg.source),
        "config": cfg.values,
        "recordings": [
            {"name": m.name, "path": m.recording.path, "sha256": m.recording.sha256,
             "validation": None if m.validation_recording is None else
             {"path": m.validation_recording.path, "sha256": m.validation_recording.sha256}}
            for m in models],
    }


def write_design(result: DesignResult, out_dir, *, report: bool = True,
                 progress: _Progress | None = None) -> list[Path]:
    """Write the artifacts (and the report) of ``result`` into ``out_dir`` atomically."""
    from .artifacts import write_artifact

    prog = progress or _Progress(STAGES, enabled=False)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".designer-staging-", dir=out))
    try:
        with prog.stage("artifacts (validated against their JSON Schemas)"):
            write_artifact(stage / "models.json", result.models_doc, "models")
            write_artifact(stage / "synthesis.json", result.synthesis_doc, "synthesis")
            write_artifact(stage / "gains.json", result.gains_doc, "gains")
            write_artifact(stage / "validation.json", result.validation_doc, "validation")
        if report:
            from reports import render_report

            with prog.stage("HTML report"):
                render_report(stage, title=result.name)
        written = []
        for name in ARTIFACTS:
            if (stage / name).exists():
                (stage / name).replace(out / name)
                written.append(out / name)
        return written
    finally:
        shutil.rmtree(stage, ignore_errors=True)
