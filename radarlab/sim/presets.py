"""The paper's experiment set-ups as :class:`radarlab.session.Session` objects.

* ``anechoic`` - Radar A; 30 USRR interferers in 6 arrays of 5 at 7 m (arrays at -25 ... +25
  deg), one 10 dBsm corner reflector at 3.5 m; activation 0, 5, 15, 30 (one array, three, all
  six). The USRRs run "waveforms consistent with the simulation settings": the paper's table
  types LRR, SRR, SBZA in turn (:data:`CHAMBER_TYPES`), each drawn once per realisation, at the
  USRR's EIRP (one 10 dBm element through 6.5 dBi).
* ``field-a`` - Radar A; 15 interferers in 3 arrays at 5, 10 and 15 m emulating 35 dBm LRRs at
  55, 110 and 165 m (R_field = R_sim sqrt(P_field / P_sim): each radiates 14.17 dBm EIRP) with
  LRR waveforms; three 10 dBsm reflectors at 20, 40 and 60 m; activated one by one; simulated
  where the radars stood (``placement = "field"``).
* ``field-b`` - Radar B (:data:`RADAR_B`, stepped FM: :data:`RADAR_B_CARRIER_STEP_HZ`); 30
  interferers at 5-30 m, the first 20 with the paper's waveforms (LRR / SRR / SBZA draws), the
  last 10 with waveforms like Radar B's without the stepping (slope within 3 %, ramp start
  within 20 MHz of its first chirp's, at the interferer hardware's 25-30 FPS); reflectors at
  20, 60, 100, 140, 180 and 200 m; activated one by one.

Every preset states ``[simulation] realisations`` and ``frames_per_step``: hardware draws and
frames of every step per draw, enough for a standard error of about 0.5 dB per step.

The unknowns the paper does not give are stated once, here and in
:mod:`radarlab.sim.scenes`, and used by every preset and every twin; ``docs/physics.md`` gives
their reasons and what they reproduce:

* ``NOISE_FIGURE_DB = 14`` - a 77 GHz CMOS receiver (TI AWR-class data sheets: 12-15 dB);
* receive gain toward the interferers: the host's peak ``rx_gain_dbi = 14``, no pattern;
* ``USRR_EIRP_DBM = RADAR_TYPES["USRR"].eirp_dbm`` (16.5 dBm);
* carriers, drift and polarisation isolation: :mod:`radarlab.sim.scenes`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from radarlab.errors import InputError
from radarlab.physics import field_power_dbm
from radarlab.session import ActivationStep, Emulation, Interferer, Receiver, Session, Target
from radarlab.waveform import RADAR_A, RADAR_TYPES, Waveform

__all__ = [
    "CHAMBER_TYPES",
    "NOISE_FIGURE_DB",
    "PRESETS",
    "RADAR_B",
    "RADAR_B_CARRIER_STEP_HZ",
    "RADAR_B_RECEIVER_EXTRA",
    "USRR_EIRP_DBM",
    "preset_session",
    "radar_b_like_frame_rate_hz",
]

NOISE_FIGURE_DB = 14.0
USRR_EIRP_DBM = RADAR_TYPES["USRR"].eirp_dbm
#: The chamber interferers' waveform types, in activation order (the paper's simulation table).
CHAMBER_TYPES = ("LRR", "SRR", "SBZA")

#: Radar B of the experiments (detection-level LRR/SRR; its waveform is not published): an
#: LRR-class ramp (10 MHz/us, the LRR slope of the paper's table) with a 300 m IF-limited range
#: so that reflectors out to 200 m fit. It is stepped FM (paper): see RADAR_B_CARRIER_STEP_HZ.
RADAR_B = Waveform(
    carrier_hz=77.0e9,
    slope_hz_per_s=10e12,
    sample_rate_hz=20e6,
    n_samples=256,
    chirp_duration_s=20e-6,
    pri_s=25e-6,
    n_chirps=256,
    frame_rate_hz=20.0,
    n_rx=4,
    name="radar-b",
)
#: Radar B's carrier step from chirp to chirp, Hz: 0.5 MHz, so that the stepped train's
#: unambiguous range c / (2 * step) = 300 m equals the chirp's IF-limited range; over the 256
#: chirps of a frame the carrier climbs 128 MHz (77.000-77.128 GHz), and the frame occupies
#: 77.000-77.328 GHz with the 200 MHz sweep.
RADAR_B_CARRIER_STEP_HZ = 0.5e6
#: The ``[receiver]`` keys that make a host Radar B's stepped FM (every chirp its own step).
RADAR_B_RECEIVER_EXTRA = {"carrier_step_hz": RADAR_B_CARRIER_STEP_HZ, "n_carrier_steps": 0}


def radar_b_like_frame_rate_hz(index: int) -> float:
    """Frame rate of the field-b experiment's interferer ``index`` (0-based, 20-29) with a ramp
    like Radar B's, Hz: the interferer hardware's own rate, spread over the paper's 25-30 FPS
    (its ramp is Radar B's; its frame timing is not, so it does not lock to the host's frames)."""
    return 25.0 + 5.0 * (int(index) - 20) / 9.0


def _receiver(extra: dict | None = None, **kwargs: float) -> Receiver:
    base = dict(tx_power_dbm=10.0, tx_gain_dbi=14.0, rx_gain_dbi=14.0, noise_figure_db=NOISE_FIGURE_DB)
    base.update(kwargs)
    return Receiver(**base, extra=dict(extra or {}))


def _stepwise(
    order: Sequence[int], counts: Sequence[int], frames_per_step: int
) -> tuple[ActivationStep, ...]:
    return tuple(
        ActivationStep(tuple(order[:c]), start_frame=j * frames_per_step) for j, c in enumerate(counts)
    )


def _anechoic() -> Session:
    arrays = (-25.0, -15.0, -5.0, 5.0, 15.0, 25.0)
    itfs = tuple(
        Interferer(
            id=5 * a + k + 1,
            range_m=7.0,
            azimuth_deg=az + 1.0 * (k - 2),
            erp_dbm=USRR_EIRP_DBM,
            waveform=CHAMBER_TYPES[(5 * a + k) % len(CHAMBER_TYPES)],
            array=a + 1,
            name="USRR",
        )
        for a, az in enumerate(arrays)
        for k in range(5)
    )
    return Session(
        name="anechoic",
        environment="anechoic",
        radar="A",
        waveform=RADAR_A,
        receiver=_receiver(),
        targets=(Target("cr", 10.0, 3.5),),
        interferers=itfs,
        activation=_stepwise([p.id for p in itfs], (0, 5, 15, 30), 4),
        simulation={"n_frames": 16, "realisations": 96, "frames_per_step": 4},
        description="Anechoic chamber: 30 USRRs in 6 arrays of 5 at 7 m, one 10 dBsm corner reflector",
    )


def _field_a() -> Session:
    itfs = []
    for a, (r_field, r_sim) in enumerate(((5.0, 55.0), (10.0, 110.0), (15.0, 165.0))):
        p_field = float(field_power_dbm(r_sim, 35.0, r_field))
        for k in range(5):
            itfs.append(
                Interferer(
                    id=5 * a + k + 1,
                    range_m=r_field,
                    azimuth_deg=-6.0 + 3.0 * k,
                    erp_dbm=p_field,
                    waveform="LRR",
                    array=a + 1,
                    emulates=Emulation(r_sim, 35.0),
                )
            )
    return Session(
        name="field-a",
        environment="field",
        radar="A",
        waveform=RADAR_A,
        receiver=_receiver(),
        targets=tuple(
            Target(f"cr{int(r)}", 10.0, r, az) for r, az in ((20.0, -5.0), (40.0, 0.0), (60.0, 5.0))
        ),
        interferers=tuple(itfs),
        activation=_stepwise([p.id for p in itfs], range(16), 2),
        simulation={"n_frames": 32, "placement": "field", "realisations": 96, "frames_per_step": 2},
        description="Field, Radar A: 15 interferers at 5/10/15 m emulating 35 dBm LRRs at 55/110/165 m",
    )


def _field_b() -> Session:
    host_wf = RADAR_B
    itfs = []
    kinds = ("LRR", "SRR", "SBZA")
    for j in range(30):
        r = 5.0 + 5.0 * (j // 5)
        if j < 20:
            wf: Waveform | str = kinds[j % 3]
        else:
            # like Radar B without the stepping: slope within +-3 %, ramp start within +-20 MHz
            # of its first chirp's, PRI within +-0.5 %, same sampling; carriers as stated
            f = 1.0 + 0.03 * ((j - 25) / 5.0)
            wf = host_wf.replace(
                slope_hz_per_s=host_wf.slope_hz_per_s * f,
                carrier_hz=host_wf.carrier_hz + 4e6 * (j - 25),
                pri_s=host_wf.pri_s * (1.0 + 0.001 * (j - 25)),
                frame_rate_hz=radar_b_like_frame_rate_hz(j),
                n_rx=1,
                name="radar-b-like",
            )
        itfs.append(
            Interferer(
                id=j + 1,
                range_m=r,
                azimuth_deg=-10.0 + 4.0 * (j % 6),
                erp_dbm=float(field_power_dbm(55.0, 35.0, 5.0)),
                waveform=wf,
                array=j // 5 + 1,
            )
        )
    return Session(
        name="field-b",
        environment="field",
        radar="B",
        waveform=host_wf,
        receiver=_receiver(RADAR_B_RECEIVER_EXTRA, tx_power_dbm=12.0, tx_gain_dbi=23.0, rx_gain_dbi=23.0),
        targets=tuple(Target(f"cr{int(r)}", 10.0, r) for r in (20.0, 60.0, 100.0, 140.0, 180.0, 200.0)),
        interferers=tuple(itfs),
        activation=_stepwise([p.id for p in itfs], range(31), 1),
        simulation={"n_frames": 31, "realisations": 32, "frames_per_step": 1},
        description="Field, Radar B (stepped FM): 30 interferers, last 10 like Radar B; reflectors to 200 m",
    )


PRESETS: dict[str, Callable[[], Session]] = {"anechoic": _anechoic, "field-a": _field_a, "field-b": _field_b}


def preset_session(name: str) -> Session:
    """One of the paper's set-ups: ``anechoic``, ``field-a``, ``field-b``."""
    from radarlab.sim.scenes import validate_for_simulation

    try:
        make = PRESETS[name.lower()]
    except KeyError:
        raise InputError(
            f"unknown layout {name!r}", fix=f"use one of {', '.join(PRESETS)} or a session"
        ) from None
    return validate_for_simulation(make())
