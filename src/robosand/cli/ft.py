"""``robosand ft``: the ATI Net F/T force/torque sensor (RDT over UDP)."""

from __future__ import annotations

import click

from . import lazy_group
from .common import Quantity, config_option, emit, json_option, load_cfg, table
from .common import FiniteRange  # float options: finite only


@lazy_group("ft", "ATI Net F/T sensor (RDT over UDP).")
def ft():
    pass


@click.command(name="read")
@click.option("--address", required=True, metavar="HOST[:PORT]",
              help="The sensor's address; the port defaults to RDT's 49152 (config devices.netft_port).")
@click.option("--samples", type=click.IntRange(min=1), default=100, show_default=True, help="Samples to read.")
@click.option("--timeout", type=Quantity("time", positive=True), default=None,
              help="Seconds without data before giving up (default 0.5s, config devices.netft_timeout).")
@click.option("--counts-per-force", type=FiniteRange(min=0, min_open=True), default=None,
              help="Counts per N, finite in 1..1e9 (default 1e6, config devices.counts_per_force).")
@click.option("--counts-per-torque", type=FiniteRange(min=0, min_open=True), default=None,
              help="Counts per N m, finite in 1..1e9 (default 1e6, config devices.counts_per_torque).")
@click.option("--tare", is_flag=True, help="Subtract the mean of the first samples (software bias) first.")
@config_option
@json_option
def read(address, samples, timeout, counts_per_force, counts_per_torque, tare, config_path, as_json):
    """Stream N samples from a Net F/T and print their mean, rate and drops.

    A sensor that sends nothing within the timeout is an error (exit status 1)
    that says "timeout" and counts what did arrive (malformed, late, out of the
    sequence window). A sample whose RDT status word is not 0 is a sensor
    fault: exit status 1, naming the status bits.

    \b
    Examples:
      robosand ft read --address 192.168.1.1
      robosand ft read --address 192.168.1.1:49152 --samples 1000 --json
      robosand ft read --address sensor.local --counts-per-force 1000000 --counts-per-torque 1000000
    """
    from ..devices import DeviceError
    from ..devices.netft import NetFT, check_counts, parse_address, status_bits

    cfg = load_cfg(config_path).devices
    cpf = check_counts(*((counts_per_force, "--counts-per-force") if counts_per_force is not None
                         else (cfg.counts_per_force, "devices.counts_per_force")))
    cpt = check_counts(*((counts_per_torque, "--counts-per-torque") if counts_per_torque is not None
                         else (cfg.counts_per_torque, "devices.counts_per_torque")))
    host, port = parse_address(address, int(cfg.netft_port))
    timeout = cfg.netft_timeout if timeout is None else timeout
    with NetFT(host, port, counts_per_force=cpf, counts_per_torque=cpt, timeout=timeout) as sensor:
        bias = sensor.tare(int(cfg.tare_samples)).tolist() if tare else None
        data = sensor.collect(samples, timeout=timeout)
        st = sensor.stats
        if st.status_faults:
            raise DeviceError(f"Net F/T {host}:{port}: sensor fault, RDT status {status_bits(st.status_seen)} "
                              f"in {st.status_faults} of {st.received} samples")
        t = data[:, 0]
        rate = (t.size - 1) / (t[-1] - t[0]) if t.size > 1 and t[-1] > t[0] else 0.0
        res = {"address": f"{host}:{port}", "samples": int(data.shape[0]), "mean": data[:, 1:].mean(axis=0).tolist(),
               "std": data[:, 1:].std(axis=0).tolist(), "rate_hz": float(rate), "dropped": int(st.dropped),
               "malformed": int(st.malformed), "late": int(st.late), "out_of_window": int(st.out_of_window),
               "resyncs": int(st.resyncs), "status": int(st.last_status), "bias": bias}

    def human(d):
        m = d["mean"]
        table([("sensor", d["address"]), ("samples", d["samples"]),
               ("force mean", f"{m[0]:.4g} {m[1]:.4g} {m[2]:.4g} N"),
               ("torque mean", f"{m[3]:.4g} {m[4]:.4g} {m[5]:.4g} N m"),
               ("rate", f"{d['rate_hz']:.1f} Hz"), ("dropped", d["dropped"]), ("malformed", d["malformed"]),
               ("status", f"0x{d['status']:08x}")])

    emit(res, as_json, human)


ft.add_command(read)
