"""Virtual participants for ``study dry-run``: the scripted operator with a skill profile, and generated answers.

A :class:`SkillProfile` reaches the unmodified scripted driver through ordinary session flags:

=================== ==================================================== =========================================
profile field       meaning                                              session flags
=================== ==================================================== =========================================
reaction_delay_ms   time from seeing the arm to moving the stick [ms]    ``--inject-delay MS``
noise_ms            trial-to-trial spread of that reaction [ms]          ``--inject-jitter MS`` (uniform +-MS)
lapse               fraction of stick updates missed                     ``--inject-loss P``
overshoot           extra gain (0 = none): the stick saturates at        ``--scripted-full-stick-m 0.10/(1+o)``,
                    1/(1+o) of the usual error, so with a delay the      ``--scripted-full-stick-rad 0.25/(1+o)``
                    tool overshoots and hunts
speed_scale         how fast the operator dares to go                    ``--max-linear``, ``--max-angular``
                                                                         (x the plan's values, default 0.25, 0.5)
=================== ==================================================== =========================================

Each trial also has its own ``--seed``. An interface's ``virtual`` table in the plan adjusts the profile on that
interface (delays, noise, lapse and overshoot add; speed_scale multiplies), e.g. the dissertation's ~270 ms
master-arm lag. Answers come from a seeded RNG driven by the trial's outcome, so a dry-run is reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from app.core.errors import ConfigError
from app.tools.study.answering import Answerer
from app.tools.study.entities import Interface, Participant
from app.tools.study.questionnaires import SUS_ITEMS, TLX_KEYS, overall_questions, sus_score

ROSTER = (  # the dissertation's five operators (section 4.7.3), cycled for virtual participants
    ("Fitter", (), "Nil"), ("Boilermaker", ("Forklift", "Overhead Crane", "Telehandler"), "Game Consoles"),
    ("Fitter", ("20ton Crane", "Bucket Truck", "Forklift"), "Minimal"),
    ("Rigger Supervisor", ("20ton Crane", "Elevated Work Platform", "Grader"), "Office suite, GSAP"),
    ("Fitter", ("20 Ton Crane",), "Minimal"))
POSITIVES = ("It did what you wanted it to do.", "Easy enough.", "Interface was pretty responsive.")  # 4.7.3
NEGATIVES = ("Delay - but can get used to it.", "Didn't know where the limits were.", "Controls too touchy.")


@dataclass(frozen=True)
class SkillProfile:
    """A virtual operator's skill (see the module docstring for the flags each field sets)."""

    reaction_delay_ms: float = 150.0
    noise_ms: float = 20.0
    lapse: float = 0.0
    overshoot: float = 0.0
    speed_scale: float = 1.0

    def __post_init__(self) -> None:
        if not (self.reaction_delay_ms >= 0 and self.noise_ms >= 0 and self.overshoot >= 0):
            raise ConfigError("skill profile: reaction_delay_ms, noise_ms [ms] and overshoot must be >= 0")
        if not (0 <= self.lapse < 1 and self.speed_scale > 0):
            raise ConfigError("skill profile: lapse must be in [0, 1) and speed_scale > 0")

    def on(self, interface: Interface) -> SkillProfile:
        """This profile on ``interface`` (its plan ``virtual`` table applied)."""
        v = interface.virtual  # keys checked by Interface against VIRTUAL_KEYS
        return replace(self, reaction_delay_ms=self.reaction_delay_ms + v.get("reaction_delay_ms", 0.0),
                       noise_ms=self.noise_ms + v.get("noise_ms", 0.0),
                       lapse=min(0.9, self.lapse + v.get("lapse", 0.0)),
                       overshoot=self.overshoot + v.get("overshoot", 0.0),
                       speed_scale=self.speed_scale * v.get("speed_scale", 1.0))

    def flags(self, base: tuple[str, ...] = ()) -> list[str]:
        """Session flags for this profile; speeds scale the values in ``base`` flags (or the CLI defaults)."""
        linear, angular = _flag(base, "--max-linear", 0.25), _flag(base, "--max-angular", 0.5)
        gain = 1.0 + self.overshoot
        return ["--inject-delay", f"{self.reaction_delay_ms:.1f}", "--inject-jitter", f"{self.noise_ms:.1f}",
                "--inject-loss", f"{self.lapse:.3f}", "--scripted-full-stick-m", f"{0.10 / gain:.4f}",
                "--scripted-full-stick-rad", f"{0.25 / gain:.4f}", "--max-linear", f"{linear * self.speed_scale:.4f}",
                "--max-angular", f"{angular * self.speed_scale:.4f}"]


def _flag(flags: tuple[str, ...], name: str, default: float) -> float:
    """The last value given to ``name`` in ``flags`` (``--x V`` or ``--x=V``), else ``default``."""
    value = default
    for i, f in enumerate(flags):
        if f == name and i + 1 < len(flags):
            value = float(flags[i + 1])
        elif f.startswith(name + "="):
            value = float(f.split("=", 1)[1])
    return value


def virtual_participants(n: int, seed: int) -> list[tuple[Participant, SkillProfile]]:
    """``n`` participants V1..Vn with the dissertation's profiles (cycled) and random skill profiles."""
    if n < 1:
        raise ConfigError(f"--participants must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        trade, quals, literacy = ROSTER[k % len(ROSTER)]
        skill = SkillProfile(reaction_delay_ms=float(rng.uniform(60, 250)), noise_ms=float(rng.uniform(0, 50)),
                             lapse=float(rng.uniform(0, 0.05)), overshoot=float(rng.uniform(0, 0.8)),
                             speed_scale=float(rng.uniform(0.7, 1.3)))
        p = Participant(id=f"V{k + 1}", trade=trade, machinery_qualifications=quals, computer_literacy=literacy,
                        extra={"virtual": True, "skill": {k: round(v, 3) for k, v in skill.__dict__.items()}})
        out.append((p, skill))
    return out


class VirtualAnswers(Answerer):
    """Generated questionnaire answers of one virtual participant (seeded; driven by each trial's outcome)."""

    def __init__(self, pid: str, seed: int) -> None:
        self.rng = np.random.default_rng([seed, sum(map(ord, pid))])
        self.bias = float(self.rng.normal(0, 8))  # [TLX points] this person rates everything higher or lower

    def _difficulty(self, metrics: dict) -> float:
        """0 (easy) .. 1 (hard) from the trial's metrics."""
        fail = 0.0 if metrics.get("success") else 1.0
        hits = min(1.0, (metrics.get("collisions") or 0) / 5)
        off = min(1.0, 10 * ((metrics.get("twist_tracking") or {}).get("off_axis_ratio") or 0.0))
        return float(np.clip(0.2 + 0.45 * fail + 0.2 * hits + 0.15 * off, 0, 1))

    def ready(self, text: str) -> None:
        """A virtual participant is always ready."""

    def trial(self, title: str, metrics: dict, task: str) -> dict:
        d = self._difficulty(metrics)
        base = {"mental": 30 + 50 * d, "physical": 15 + 30 * d, "temporal": 25 + 40 * d,
                "performance": 10 + 80 * d, "effort": 30 + 50 * d, "frustration": 10 + 70 * d}
        tlx = {k: int(np.clip(5 * round((base[k] + self.bias + self.rng.normal(0, 7)) / 5), 0, 100))
               for k in TLX_KEYS}
        ok = bool(metrics.get("success"))
        pos = str(self.rng.choice(POSITIVES)) if not ok else f"Was able to complete the {task.lower()} task."
        neg = str(self.rng.choice(NEGATIVES)) if ok else f"Could not finish the {task.lower()} task."
        return {"tlx": tlx, "positives": pos, "negatives": neg}

    def final(self, interfaces: dict[str, str], mean_tlx: dict[str, float]) -> dict:
        """Overall questions and SUS: lower workload on an interface -> better SUS and preference."""
        quality = {i: float(np.clip(1 - mean_tlx.get(i, 50.0) / 100 + self.rng.normal(0, 0.05), 0, 1))
                   for i in interfaces}
        ranked = sorted(interfaces, key=lambda i: -quality[i])
        sus = {}
        for i in interfaces:
            q = quality[i]
            items = [int(np.clip(round((1 + 4 * q if k % 2 == 0 else 5 - 4 * q) + self.rng.normal(0, 0.5)), 1, 5))
                     for k in range(len(SUS_ITEMS))]
            sus[i] = {"items": items, "score": sus_score(items)}
        keys = [q.key for q in overall_questions(tuple(interfaces.values()))]
        values = [ranked[0], "It did what I wanted.", ranked[0], "Followed what I was doing.", ranked[0],
                  "Easiest to control.", ranked[-1], "Not responsive.", "Faster response.",
                  "Feedback when a joint limit is reached."]
        return {"overall": dict(zip(keys, values, strict=True)), "sus": sus}
