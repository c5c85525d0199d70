"""A twin whose truth differs from the defaults, shared by the commissioning and profile-run tests:
stiffness x1.5 (6000 N/m), the three poles moved (1.2 s, 13 ms, 5 ms), rpm slope x1.3, k_p 2.05e-9
with 1 % trial-to-trial scatter; optionally a transport delay."""

K_P, STIFFNESS, TAUS, RPM_DROP = 2.05e-9, 6000.0, (1.2, 0.013, 0.005), 12.0 * 1.3


def odd_toml(delay_s: float | None = None) -> str:
    """The odd twin as [twin.*] TOML (``delay_s``: a transport delay, s)."""
    delay = "" if delay_s is None else f'delay = "{delay_s * 1e3:g}ms"\n'
    return f"""
[twin.plant]
stiffness = "{STIFFNESS}N/m"
tau_1 = "{TAUS[0]}s"
tau_2 = "{TAUS[1] * 1e3}ms"
tau_3 = "{TAUS[2] * 1e3}ms"
{delay}
[twin.sander]
rpm_drop_per_n = {RPM_DROP}

[twin.material]
k_p = {K_P}
k_p_sigma = {0.01 * K_P}
"""
