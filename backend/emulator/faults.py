"""Fault injection for the emulator (``laseralign emulate --fault ...``), in emulator time.

    link-drop:at=T,for=D[,device=DEVICE]                 the link(s) carry nothing from T to T+D
                                                          (default: every link)
    reboot:at=T[,device=DEVICE]                          the device power-cycles at T (default: the
                                                          transmitter): silent for REBOOT_S, then a new
                                                          boot id, sequence numbers from 0, state lost
    beam-block:at=T,for=D                                 something stands in the beam from T to T+D
    garble:rate=R                                         each frame a device sends is corrupted with
                                                          probability R (one bit flipped; seeded)

DEVICE: ``transmitter``, ``detector`` (detector 0, link "det") or ``detector1`` .. ``detector7``
(link "det1" .. "det7"; ``detector0`` = ``detector``).

T and D are seconds of emulator time (the world's clock: wall-clock time in real time, the host's
``sim_advance`` in lockstep; while a link is down in lockstep the server advances the world itself,
since nobody else can). Pure: the plan answers questions about times; the core and the server act.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from api_schema.protocol import DETECTOR_NAMES

REBOOT_S = 0.5  # a rebooting device is silent this long, then announces its new session
FORMS = ("link-drop:at=T,for=D[,device=transmitter|detector|detector1..detector7]",
         "reboot:at=T[,device=transmitter|detector|detector1..detector7]", "beam-block:at=T,for=D", "garble:rate=R")
_LINK_OF = {"transmitter": "tx", "detector": "det",
            **{f"detector{i}": name for i, name in enumerate(DETECTOR_NAMES)}}
_KEYS = {"link-drop": ({"at", "for"}, {"device"}), "reboot": ({"at"}, {"device"}),
         "beam-block": ({"at", "for"}, set()), "garble": ({"rate"}, set())}


@dataclass(frozen=True)
class Fault:
    kind: str  # link-drop, reboot, beam-block, garble
    at_s: float = 0.0
    for_s: float = 0.0
    links: tuple[str, ...] = ("tx", "det")
    rate: float = 0.0
    every_link: bool = False  # a link-drop without ``device``: every link (the transmitter's, each detector's)

    def hits(self, link: str) -> bool:
        return self.every_link or link in self.links

    @property
    def end_s(self) -> float:
        return self.at_s + (REBOOT_S if self.kind == "reboot" else self.for_s)


def parse_fault(text: str) -> Fault:
    """One ``--fault`` value; ValueError naming what is wrong and the accepted forms."""
    forms = "; ".join(FORMS)
    kind, _, rest = text.strip().partition(":")
    if kind not in _KEYS:
        raise ValueError(f"--fault {text!r}: unknown fault {kind!r}; accepted: {forms}")
    required, optional = _KEYS[kind]
    fields: dict[str, str] = {}
    for part in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = part.partition("=")
        if not eq or key not in required | optional:
            raise ValueError(f"--fault {text!r}: unexpected {part!r}; accepted: {forms}")
        fields[key] = value
    missing = required - fields.keys()
    if missing:
        raise ValueError(f"--fault {text!r}: missing {', '.join(sorted(missing))}; accepted: {forms}")
    try:
        num = {k: float(v) for k, v in fields.items() if k != "device"}
    except ValueError:
        raise ValueError(f"--fault {text!r}: at, for and rate are numbers (seconds, probability)") from None
    if any(v < 0 for v in num.values()) or num.get("rate", 0.0) > 1:
        raise ValueError(f"--fault {text!r}: at and for must be >= 0 s, rate within 0..1")
    device = fields.get("device")
    if device is not None and device not in _LINK_OF:
        raise ValueError(f"--fault {text!r}: device must be transmitter or detector (with several: detector1.."
                         f"detector7; detector = detector0), not {device!r}")
    links = (_LINK_OF[device],) if device else (("tx",) if kind == "reboot" else ("tx", "det"))
    every = device is None and kind == "link-drop"
    return Fault(kind, num.get("at", 0.0), num.get("for", 0.0), links, num.get("rate", 0.0), every)


class FaultPlan:
    """The faults of one emulator run. ``seed`` makes the garbling reproducible."""

    def __init__(self, faults: list[Fault] | tuple[Fault, ...] = (), seed: int = 0):
        self.faults = tuple(faults)
        self._rng = np.random.default_rng([seed, 0xFA17])
        self._rebooted: set[int] = set()  # indices of reboots already carried out

    @classmethod
    def parse(cls, texts: list[str] | None, seed: int = 0) -> FaultPlan:
        return cls([parse_fault(t) for t in texts or ()], seed)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def _active(self, kind: str, t_s: float, link: str | None = None):
        return [f for f in self.faults if f.kind == kind and f.at_s <= t_s < f.end_s
                and (link is None or f.hits(link))]

    def link_down(self, link: str, t_s: float) -> bool:
        """Nothing passes on ``link`` at ``t_s`` (dropped, or the device is rebooting)."""
        return bool(self._active("link-drop", t_s, link) or self._active("reboot", t_s, link))

    def any_link_down(self, t_s: float) -> bool:
        return bool(self._active("link-drop", t_s) or self._active("reboot", t_s))

    def beam_blocked(self, t_s: float) -> bool:
        return bool(self._active("beam-block", t_s))

    def boundaries(self, t0_s: float, t1_s: float) -> list[float]:
        """Times strictly inside (t0, t1] where a fault starts or ends, in order."""
        edges = {e for f in self.faults if f.kind != "garble" for e in (f.at_s, f.end_s)}
        return sorted(e for e in edges if t0_s < e <= t1_s)

    def reboots_due(self, t_s: float) -> list[str]:
        """Links whose device reboots at or before ``t_s`` and has not yet (each reboot fires once)."""
        due = []
        for i, f in enumerate(self.faults):
            if f.kind == "reboot" and i not in self._rebooted and f.at_s <= t_s:
                self._rebooted.add(i)
                due += list(f.links)
        return due

    def garble(self, frame: bytes) -> bytes:
        """With probability ``rate``, flip one bit of one byte between ``$`` and the line end."""
        rate = max((f.rate for f in self.faults if f.kind == "garble"), default=0.0)
        if rate <= 0 or self._rng.random() >= rate or len(frame) < 4:
            return frame
        k = int(self._rng.integers(1, len(frame) - 2))
        out = bytearray(frame)
        out[k] ^= 1 << int(self._rng.integers(0, 7))  # bits 0-6: stays ASCII
        if out[k] in b"$\r\n":
            out[k] = ord("#")
        return bytes(out)
