"""Calibration of k_p (thesis ch. 4) on the twin's trials of App. A."""

import json

import numpy as np
import pytest

from robosand.calibration import KpCalibration, clean_rpm, fit_through_origin, load_trials, linear_speed
from robosand.config import LBF, Config
from robosand.twin.trials import APPENDIX_A, appendix_a, generate_trials, panel_gradient, write_trials

DURATION = 20.0  # s per trial: the claims below do not depend on the length, and this keeps the tests fast


def _make(tmp_path_factory, name, **kw):
    d = tmp_path_factory.mktemp(name)
    write_trials(generate_trials(Config(), duration=kw.pop("duration", DURATION), **kw), d)
    return d


def _true_fit(cal, folder):
    """The least-squares fit of the measured volumes on the twin's TRUE W/mu (truth.json)."""
    truth = json.loads((folder / "truth.json").read_text())
    W = {r["trial"]: r["work_over_mu_j"] for r in truth["trials"]}
    train = [r for r in cal.per_trial_ if r.role == "train"]
    x = np.array([W[r.trial] for r in train])
    return fit_through_origin(x, [r.volume_m3 for r in train]), x, truth


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return _make(tmp_path_factory, "trials", seed=7)


def test_appendix_a_roles_are_derived_from_the_list():
    specs = appendix_a()
    assert len(specs) == len(APPENDIX_A) == 32
    # App. A: "trials 11, 12, 13, 27 and 31 repeat earlier parameters" (ch. 4).
    assert [s.number for s in specs if s.role == "validate"] == [11, 12, 13, 27, 31]
    train = [(s.panel, s.force_max_lbf, s.velocity_max_mps) for s in specs if s.role == "train"]
    # Ch. 4: 3 panels x 3 forces x 3 speeds, each exactly once.
    full = {(p, f, v) for p in ("flat", "moose-nose", "sidewall") for f in (3.0, 4.5, 6.0) for v in (0.09, 0.135, 0.18)}
    assert len(train) == 27 and set(train) == full
    # Ch. 4: "two for each curved part, and one for the single flat part".
    val = [s.panel for s in specs if s.role == "validate"]
    assert sorted(val) == ["flat", "moose-nose", "moose-nose", "sidewall", "sidewall"]
    for s in specs:
        if s.role == "validate":
            first = next(t for t in specs if t.name == s.repeats)
            assert (first.panel, first.force_max_lbf, first.velocity_max_mps) == (s.panel, s.force_max_lbf,
                                                                                 s.velocity_max_mps)
            assert first.number < s.number


def test_roles_follow_any_list():
    order = [("flat", 3.0, 0.09), ("flat", 3.0, 0.18), ("flat", 3.0, 0.09)]
    assert [s.role for s in appendix_a(order)] == ["train", "train", "validate"]


def test_pipeline_matches_the_fit_on_true_work(folder):
    cal = KpCalibration().fit(load_trials(folder))
    k_true, _, _ = _true_fit(cal, folder)
    # The pipeline loses nothing to rpm noise, spikes and 6e7 pins, F/T noise or differentiation: 0.5 %.
    assert cal.k_p_ == pytest.approx(k_true, rel=5e-3)
    truth = {r["trial"]: r for r in json.loads((folder / "truth.json").read_text())["trials"]}
    for r in cal.per_trial_:
        assert r.work_over_mu_j == pytest.approx(truth[r.trial]["work_over_mu_j"], rel=5e-3)
        # Both masses are read to the scale's 0.01 g, so the volume is within 0.01 g / rho of the truth.
        cfg = Config()
        bound = cfg.twin_trials.scale_resolution / cfg.material.density
        assert abs(r.volume_m3 - truth[r.trial]["volume_m3"]) <= bound * (1 + 1e-9)


def test_skipping_rpm_cleaning_breaks_it(folder):
    trials = load_trials(folder)
    k_true, _, _ = _true_fit(KpCalibration().fit(trials), folder)
    raw = KpCalibration(clean_rpm=False).fit(trials)
    # 6e7-rpm pins while the pad is pressed (and spikes) inflate W/mu: far beyond the 0.5 % above.
    assert abs(raw.k_p_ / k_true - 1) > 0.05
    no_median = KpCalibration(rpm_median_window=1).fit(trials)  # pins cleaned, spikes kept
    assert no_median.k_p_ < k_true * (1 - 5e-4)  # spikes only raise the rpm (x U(0, 3), mean 1.5)


@pytest.mark.parametrize("k_p,sigma,seeds", [(1.362e-9, 2.263e-10, (1, 2, 3)), (2.5e-9, 4e-10, (4, 5))])
def test_recovers_the_twins_k_p(tmp_path_factory, k_p, sigma, seeds):
    errs = []
    for seed in seeds:
        d = _make(tmp_path_factory, f"kp{seed}", k_p=k_p, sigma=sigma, seed=seed, duration=10.0)
        cal = KpCalibration().fit(load_trials(d))
        _, W, _ = _true_fit(cal, d)
        # Standard error of the LS slope through the origin when each point's own constant has sd sigma:
        # sigma sqrt(sum W^4) / sum W^2 (>= sigma / sqrt(27), equal for equal W).
        se = sigma * np.sqrt(np.sum(W**4)) / np.sum(W**2)
        assert se >= sigma / np.sqrt(27) * 0.999
        assert abs(cal.k_p_ - k_p) < 4 * se
        # sigma from the 27 trials' own constants: s/sigma has sd ~ 1/sqrt(52) = 14 %.
        assert 0.55 * sigma < cal.sigma_ < 1.45 * sigma
        errs.append((cal.k_p_ - k_p) / se)
    assert abs(np.mean(errs)) < 4 / np.sqrt(len(errs))


def test_groups_and_validation(folder):
    cal = KpCalibration().fit(load_trials(folder))
    d = cal.to_json()
    assert set(d) == {"k_p", "sigma", "n_train", "n_validate", "trials", "groups", "validation"}
    assert (d["n_train"], d["n_validate"]) == (27, 5)
    assert set(d["groups"]["panel"]) == {"flat", "moose-nose", "sidewall"}
    assert set(d["groups"]["velocity"]) == {"0.09", "0.135", "0.18"}
    assert set(d["groups"]["force"]) == {"3", "4.5", "6"}
    for kind in ("panel", "velocity", "force"):
        assert sum(g.n for g in cal.groups_[kind].values()) == 27
    by = {r.trial: r for r in cal.per_trial_}
    for v in cal.validation_:
        assert v.predicted_m3 == pytest.approx(cal.k_p_ * by[v.trial].work_over_mu_j)
        assert v.z == pytest.approx((by[v.trial].k_p - cal.k_p_) / cal.sigma_)
        assert len(v.training_match) == 1
    # sigma by the ordinary standard deviation of the 27 training constants (4.3)
    assert cal.sigma_ == pytest.approx(np.std([r.k_p for r in cal.per_trial_ if r.role == "train"], ddof=1))


def _group_z(cal, sigma, q):
    """(g.k_p - k_p) / sd for every group fit, sd from the trials' own scatter and the scale's rounding.

    Each training trial's volume is ``y_i = k_i W_i + e_i``, ``k_i`` with sd ``sigma`` and ``e_i`` the
    difference of two masses rounded to the scale's resolution (sd ``q``). A least-squares fit through
    the origin over a set of trials is ``sum W_i y_i / sum W_i^2``, so with ``v_i = W_i^2 sigma^2 + q^2``
    the group fit g and the all-trials fit a have ``var g = sum_g W^2 v / S_g^2``,
    ``var a = sum W^2 v / S^2`` and ``cov(g, a) = sum_g W^2 v / (S_g S)`` (g's trials are a's).
    """
    train = {r.trial: r for r in cal.per_trial_ if r.role == "train"}
    W = {t: r.work_over_mu_j for t, r in train.items()}
    v = {t: W[t] ** 2 * sigma**2 + q**2 for t in train}
    S = sum(w * w for w in W.values())
    var_a = sum(W[t] ** 2 * v[t] for t in train) / S**2
    z = []
    for kind in ("panel", "velocity", "force"):
        for g in cal.groups_[kind].values():
            Sg = sum(W[t] ** 2 for t in g.trials)
            Vg = sum(W[t] ** 2 * v[t] for t in g.trials)
            sd = np.sqrt(Vg / Sg**2 + var_a - 2 * Vg / (Sg * S))
            z.append((g.k_p - cal.k_p_) / sd)
    return np.array(z)


def test_group_fits_agree_within_their_standard_error_over_many_seeds(tmp_path_factory):
    """4.4: the twin's constants do not depend on panel, speed or force, so each group's fit differs from
    the all-trials fit only by the trials' scatter. The bound is Bonferroni's at a 0.1 % family-wise false
    alarm over the 180 fits (9 groups x 20 seeds): |z| < 4.7 (a normal z exceeds it with probability
    2.6e-6; measured max 4.27, seed 14's 0.09 m/s group). The mean z^2 must be near 1 (measured 1.17),
    so the standard error is neither under- nor overstated."""
    cfg = Config()
    sigma = cfg.material.k_p_sigma
    q = np.sqrt(2 / 12) * cfg.twin_trials.scale_resolution / cfg.material.density  # two rounded masses
    zs = []
    for seed in range(20):
        d = _make(tmp_path_factory, f"groups{seed}", seed=seed, duration=5.0)
        zs.append(_group_z(KpCalibration().fit(load_trials(d)), sigma, q))
    z = np.concatenate(zs)
    assert z.size == 180
    assert np.max(np.abs(z)) < 4.7, np.round(z, 2)
    # E[z^2] = 1; the groups of one seed are correlated (they partition the same 27 trials): wide band
    assert 0.6 < np.mean(z**2) < 1.5, np.mean(z**2)


def test_density_override_scales_volume(folder):
    trials = load_trials(folder)
    a = KpCalibration().fit(trials)
    b = KpCalibration(density=2 * 1130.0).fit(trials)
    assert b.k_p_ == pytest.approx(a.k_p_ / 2)  # Eq. 4.7: dV = dm / rho


def test_clean_rpm_pins_and_spikes():
    r = np.full(100, 6000.0)
    r[:5] = 6e7
    r[50] = 18000.0
    c = clean_rpm(r)
    assert np.all(c[50:51] == 6000.0) and np.all(c[10:] == 6000.0)
    assert np.all(c[:3] == 0.0)  # 4.3: pinned readings become 0 (not the median of their neighbours)
    assert np.array_equal(clean_rpm(r, window=1)[:5], np.zeros(5))


def test_linear_speed_of_a_circle():
    t = np.arange(0, 2, 0.01)
    w, rad = 1.5, 0.1
    xyz = np.column_stack([rad * np.cos(w * t), rad * np.sin(w * t), 0 * t])
    v = linear_speed(t, xyz)
    # central differences: sin(w dt)/(w dt) of the true speed, 4e-5 low here
    assert np.allclose(v[1:-1], rad * w, rtol=1e-4)


def test_operator_path_stays_on_panel_within_limits():
    cfg = Config()
    tw = generate_trials(cfg, seed=11, duration=30.0)
    from robosand.twin.panels import get_panel

    R = cfg.sander.pad_radius
    noise = 5 * cfg.twin_trials.position_noise
    t = tw.t
    for b, s in enumerate(tw.specs):
        p = get_panel(s.panel)
        assert np.abs(tw.xyz[b, :, 0]).max() <= p.half_length - R + noise  # the whole pad stays on the panel
        assert np.abs(tw.xyz[b, :, 1]).max() <= p.half_width - R + noise
        # noise-free plan velocity from the recorded truth: regenerate the path without sensor noise
        xy = tw.xyz[b, :, :2]
        v = np.gradient(xy, t, axis=0)
        g = panel_gradient(s.panel, xy[:, 0], xy[:, 1], cfg)
        v3 = np.sqrt(np.sum(v**2, axis=1) + np.sum(g * v, axis=1) ** 2)
        smooth = np.convolve(v3, np.ones(25) / 25, mode="valid")  # average out the 20 um position noise
        assert smooth.max() <= s.velocity_max_mps * 1.01  # App. A: max velocity of the trial
        assert smooth.mean() > 0.4 * s.velocity_max_mps  # the operator does move
        f = tw.force[b]
        assert f.max() <= s.force_max_lbf * LBF + 5 * cfg.twin_trials.ft_noise  # App. A: max force
        assert np.mean(f) > 0.4 * s.force_max_lbf * LBF


def test_acceleration_is_bounded():
    from robosand.twin.operator import operator_paths

    rng = np.random.default_rng(0)
    xy, v = operator_paths(3000, 0.01, np.array([0.18, 0.09]), 1.0, np.array([[0.2, 0.15], [0.2, 0.15]]), rng)
    a = np.linalg.norm(np.diff(v, axis=1), axis=2) / 0.01
    assert a.max() <= 1.0 + 1e-9
    assert np.linalg.norm(v, axis=2).max() <= 0.18 + 1e-12
    assert np.abs(xy[..., 0]).max() <= 0.2 and np.abs(xy[..., 1]).max() <= 0.15


def test_cli_twin_trials_then_calibrate(run_cli, tmp_path):
    d = tmp_path / "trials"
    code, out, err = run_cli("twin", "trials", d, "--duration", "5s", "--seed", "3", "--json")
    assert code == 0, err
    g = json.loads(out)
    assert g["n_train"] == 27 and g["validation_trials"] == ["T11", "T12", "T13", "T27", "T31"]
    assert (d / "manifest.csv").exists() and (d / "truth.json").exists() and (d / "T32.csv").exists()
    code, out, err = run_cli("calibrate", d, "--density", "1.13g/cm^3", "--json", "--out", tmp_path / "figs")
    assert code == 0, err
    res = json.loads(out)
    assert set(res) >= {"k_p", "sigma", "n_train", "n_validate", "trials", "groups", "validation"}
    assert set(res["trials"][0]) == {"trial", "panel", "role", "work_over_mu_j", "volume_m3", "k_p"}
    assert set(res["validation"][0]) >= {"trial", "measured_m3", "predicted_m3", "z"}
    for i in range(1, 7):
        assert (tmp_path / "figs" / f"fig_4_{i}.png").stat().st_size > 1000
        assert (tmp_path / "figs" / f"fig_4_{i}.svg").exists()
    code, out, err = run_cli("calibrate", d)
    assert code == 0 and "k_p" in out


def test_twin_trials_bad_options(run_cli, tmp_path):
    for args, needle in [(("--k-p", "-1e-9"), "--k-p"), (("--duration", "0.1s"), "--duration"),
                         (("--sigma", "3rpm"), "--sigma")]:
        code, _, err = run_cli("twin", "trials", tmp_path / "x", *args)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "x").exists()  # validated before anything is written


def test_generation_is_deterministic_and_seeded():
    a = generate_trials(Config(), seed=5, duration=2.0)
    b = generate_trials(Config(), seed=5, duration=2.0)
    c = generate_trials(Config(), seed=6, duration=2.0)
    assert np.array_equal(a.rpm, b.rpm) and np.array_equal(a.mass_after_g, b.mass_after_g)
    assert not np.array_equal(a.xyz, c.xyz)
    # the tachometer log carries the artefacts of 4.3: start-up pins at 6e7 in some trials
    assert np.any(a.rpm == 6e7)


def test_report_section(tmp_path):
    from robosand.report.demo import DemoContext
    from robosand.report.sections_calibration import section_calibration

    ctx = DemoContext(Config(), tmp_path, seed=2, quick=True)
    ctx.fig_dir.mkdir(parents=True)
    s = section_calibration(ctx)
    assert ctx.cache["k_p"] == s.metrics["k_p"] > 0
    assert abs(s.metrics["relative_to_true_work_fit"]) < 5e-3
    names = [b.name for b in s.blocks if hasattr(b, "png")]
    assert names == [f"fig_4_{i}" for i in range(1, 7)]
    assert all("reproduces thesis Fig. 4." in b.reproduces for b in s.blocks if hasattr(b, "png"))
    assert (ctx.data_dir / "trials" / "manifest.csv").exists()
