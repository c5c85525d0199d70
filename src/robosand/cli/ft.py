"""``robosand ft``: the ATI Net F/T force/torque sensor (RDT over UDP)."""

from __future__ import annotations

import click

from . import lazy_group
from .common import Quantity, config_option, emit, json_option, load_cfg, table


@lazy_group("ft", "ATI Net F/T sensor (RDT over UDP).")
def ft():
    pass


@click.command(name="read")
@click.option("--address", required=True, metavar="HOST[:PORT]",
              help="The sensor's address; the port defaults to RDT's 49152 (config devices.netft_port).")
@click.option("--samples", type=click.IntRange(min=1), default=100, show_default=True, help="Samples to read.")
@click.option("--timeout", type=Quantity("time", positive=True), default=None,
              help="Seconds without data before giving up (default 0.5s, config devices.netft_timeout).")
@click.option("--counts-per-force", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Counts per N (default 1e6, config devices.counts_per_force).")
@click.option("--counts-per-torque", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Counts per N m (default 1e6, config devices.counts_per_torque).")
@click.option("--tare", is_flag=True, help="Subtract the mean of the first samples (software bias) first.")
@config_option
@json_option
def read(address, samples, timeout, counts_per_force, counts_per_torque, tare, config_path, as_json):
    """Stream N samples from a Net F/T and print their mean, rate and drops.

    A sensor that sends nothing within the timeout is an error (exit status 1)
    that says "timeout".

    \b
    Examples:
      robosand ft read --address 192.168.1.1
      robosand ft read --address 192.168.1.1:49152 --samples 1000 --json
      robosand ft read --address sensor.local --counts-per-force 1000000 --counts-per-torque 1000000
    """
    from ..devices.netft import NetFT, parse_address

    cfg = load_cfg(config_path).devices
    host, port = parse_address(address, int(cfg.netft_port))
    timeout = cfg.netft_timeout if timeout is None else timeout
    with NetFT(host, port, counts_per_force=counts_per_force or cfg.counts_per_force,
               counts_per_torque=counts_per_torque or cfg.counts_per_torque, timeout=timeout) as sensor:
        bias = sensor.tare(int(cfg.tare_samples)).tolist() if tare else None
        data = sensor.collect(samples, timeout=timeout)
        st = sensor.stats
        t = data[:, 0]
        rate = (t.size - 1) / (t[-1] - t[0]) if t.size > 1 and t[-1] > t[0] else 0.0
        res = {"address": f"{host}:{port}", "samples": int(data.shape[0]), "mean": data[:, 1:].mean(axis=0).tolist(),
               "std": data[:, 1:].std(axis=0).tolist(), "rate_hz": float(rate), "dropped": int(st.dropped),
               "malformed": int(st.malformed), "status": int(st.last_status), "bias": bias}

    def human(d):
        m = d["mean"]
        table([("sensor", d["address"]), ("samples", d["samples"]),
               ("force mean", f"{m[0]:.4g} {m[1]:.4g} {m[2]:.4g} N"),
               ("torque mean", f"{m[3]:.4g} {m[4]:.4g} {m[5]:.4g} N m"),
               ("rate", f"{d['rate_hz']:.1f} Hz"), ("dropped", d["dropped"]), ("malformed", d["malformed"]),
               ("status", f"0x{d['status']:08x}")])

    emit(res, as_json, human)


ft.add_command(read)
