"""Analysis of a recorded run: figures and a report from a rosbag2 (MCAP) bag of a walk.

``analyze_bag(bag, out_dir)`` reads the bag (a rosbag2 folder or one ``.mcap`` file; CDR
messages with ``ros2msg`` schemas, decoded by ``mcap_ros2``: no ROS installation, no rclpy),
writes PNG figures (matplotlib, Agg canvas, no pyplot state), ``report.md`` and
``report.json``, and returns the report as a dict.

What comes from where (all times are header stamps, i.e. sim time):

* steps, step times, strides, falls: ``/biped/contact`` (a step is a change of ``step_index``;
  its time is the first state stamped after the heel strike, its stride the change of
  ``stance_foot_x_m``); without it, ``/biped/walker_state`` or ``/biped/command`` step indices.
* planned vs actual joints, tracking error, torques: ``/biped/walker_state`` (reference,
  feedback, error, output effort; actuated chain joints).
* stick figure, waist and CoM paths: ``/joint_states`` mapped to chain coordinates with the
  stance leg of ``/biped/contact`` (``chain_state_from_joint_state``), the model's points / CoM,
  shifted by ``stance_foot_x_m``.
* energy, cost of transport and J_L: the efforts of ``/biped/command`` (held over each control
  period, as the plant does) times the measured joint rates of ``/joint_states``; without
  those, ``/biped/walker_state`` output effort times its feedback velocities. The report
  names the source. Positive work: ``sum_i integral max(tau_i qd_i, 0) dt`` over the actuated
  joints; COT = work / (m g distance). J_L = ``integral sum_i r_i u_i^2 dt`` (r_i = R/K_T^2).
* J_H: ``W sum_i du_i^2`` at each heel strike, du = the ``switch_impulse`` of the last command
  before the strike (the one in force), W = the ``impulse_weight`` of the plan in use.
* the plan's numbers: the ``/biped/gait_plan`` messages (``cost_continuous``, ``cost_impulse``;
  the plan rebuilt with ``plan_from_msg`` for its positive work and COT).

A missing topic skips what needs it; the report says what is missing and what was skipped.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biped_controller.bags.files import BagError, bag_files
from biped_planner.model.joints import (
    ACTUATED_JOINTS,
    ACTUATED_PHYSICAL,
    PHYSICAL_JOINTS,
    actuated_to_chain,
    physical_to_chain,
)

__all__ = ["analyze_bag", "read_bag", "bag_files", "summary_lines", "BagError", "BagData",
           "TOPICS", "FIGURES", "ACTUATED_PHYSICAL"]

T_JOINTS, T_CONTACT, T_COMMAND, T_WALKER, T_PLAN = (
    "/joint_states", "/biped/contact", "/biped/command", "/biped/walker_state", "/biped/gait_plan")
#: Topics the analysis reads.
TOPICS = (T_JOINTS, T_CONTACT, T_COMMAND, T_WALKER, T_PLAN)

#: Figure file names and the topics each needs (all of them, or one of a tuple).
FIGURES = {
    "joint_tracking.png": (T_WALKER,),
    "tracking_error.png": (T_WALKER,),
    "torques.png": ((T_WALKER, T_COMMAND),),
    "stick_figure.png": (T_JOINTS, T_CONTACT),
    "paths.png": (T_JOINTS, T_CONTACT),
    "steps.png": (T_CONTACT,),
}


# ============================================================================ reading
@dataclass
class BagData:
    files: list
    messages: dict = field(default_factory=dict)      # topic -> [(log_time_ns, decoded msg)]
    types: dict = field(default_factory=dict)         # topic -> schema name
    counts: dict = field(default_factory=dict)        # topic -> messages in the bag
    problems: list = field(default_factory=list)


def read_bag(bag_path, topics=TOPICS) -> BagData:
    """Decode the messages of ``topics`` (None: all). A topic whose schema cannot be decoded,
    or a truncated file (a recorder killed mid-run), is noted in ``problems``; what could be
    read is kept."""
    from mcap.reader import NonSeekingReader, SeekingReader
    from mcap_ros2.decoder import DecoderFactory

    data = BagData(files=[str(f) for f in bag_files(bag_path)])
    factory = DecoderFactory()
    decoders: dict = {}

    def take(path, schema, channel, message):
        topic = channel.topic
        data.counts[topic] = data.counts.get(topic, 0) + 1
        if schema is not None:
            data.types.setdefault(topic, schema.name)
        key = (path, channel.id)
        if topics is not None and topic not in topics:
            return
        if key not in decoders:
            try:
                dec = factory.decoder_for(channel.message_encoding, schema)
                if dec is None:
                    raise ValueError(f"encoding {channel.message_encoding!r}, "
                                     f"schema encoding {getattr(schema, 'encoding', None)!r}")
            except Exception as exc:          # noqa: BLE001 - any schema problem: skip the topic
                dec = None
                data.problems.append(f"{topic}: cannot decode ({exc})")
            decoders[key] = dec
        dec = decoders[key]
        if dec is None:
            return
        try:
            msg = dec(message.data)
        except Exception as exc:              # noqa: BLE001 - one bad message
            data.problems.append(f"{topic}: a message failed to decode ({exc})")
            return
        data.messages.setdefault(topic, []).append((message.log_time, msg))

    for path in data.files:
        read = 0
        with open(path, "rb") as fh:
            # the summary-based reader first; a file without a valid footer (a recorder killed
            # mid-run) is then read as a stream, up to the first incomplete record
            for kind in (SeekingReader, NonSeekingReader):
                fh.seek(0)
                try:
                    for schema, channel, message in kind(fh).iter_messages(log_time_order=False):
                        take(path, schema, channel, message)
                        read += 1
                    break
                except Exception as exc:      # noqa: BLE001 - truncated / corrupt file
                    if read == 0 and kind is SeekingReader:
                        continue
                    if read == 0 and not data.counts:
                        raise BagError(f"bag: {path} is not a readable MCAP file ({exc})") from None
                    data.problems.append(f"{Path(path).name}: read stopped after {read} messages "
                                         f"({type(exc).__name__}: {exc}); the rest of the file is lost")
                    break
    return data


# ============================================================================ series
def _stamp_ns(msg) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _sorted_unique(entries):
    """(stamp_ns array, msgs) sorted by stamp, one message per stamp (the first: a re-sent
    lockstep state or command carries the same stamp and content)."""
    if not entries:
        return np.zeros(0, np.int64), []
    ns = np.array([_stamp_ns(m) for _, m in entries], np.int64)
    order = np.argsort(ns, kind="stable")
    ns, msgs = ns[order], [entries[i][1] for i in order]
    keep = np.concatenate([[True], np.diff(ns) != 0])
    return ns[keep], [m for m, k in zip(msgs, keep) if k]


def _by_name(names, values, wanted, default=math.nan) -> np.ndarray:
    values = list(values)
    if len(values) != len(names):
        return np.full(len(wanted), default)
    index = {n: i for i, n in enumerate(names)}
    return np.array([float(values[index[n]]) if n in index else default for n in wanted])


def _joint_series(entries, problems):
    ns, msgs = _sorted_unique(entries)
    keep, pos, vel = [], [], []
    for k, m in enumerate(msgs):
        names = list(m.name)
        if any(n not in names for n in PHYSICAL_JOINTS) or len(m.position) != len(names):
            continue
        keep.append(k)
        pos.append(_by_name(names, m.position, PHYSICAL_JOINTS))
        vel.append(_by_name(names, m.velocity, PHYSICAL_JOINTS) if len(m.velocity) == len(names)
                   else np.full(6, math.nan))
    if len(keep) < len(msgs):
        problems.append(f"{T_JOINTS}: {len(msgs) - len(keep)} message(s) without the joints {PHYSICAL_JOINTS}")
    if not keep:
        return None
    return {"ns": ns[keep], "t": ns[keep] * 1e-9, "msgs": [msgs[k] for k in keep],
            "pos": np.array(pos), "vel": np.array(vel)}


def _contact_series(entries):
    ns, msgs = _sorted_unique(entries)
    if not msgs:
        return None
    force = np.array([list(m.ground_force)[:2] if len(m.ground_force) >= 2 else [math.nan] * 2 for m in msgs], float)
    return {"ns": ns, "t": ns * 1e-9, "leg": [str(m.stance_leg) for m in msgs],
            "step": np.array([int(m.step_index) for m in msgs]), "force": force,
            "foot_x": np.array([float(m.stance_foot_x_m) for m in msgs]),
            "fallen": np.array([bool(m.fallen) for m in msgs]), "reason": [str(m.fall_reason) for m in msgs]}


def _command_series(entries):
    ns, msgs = _sorted_unique(entries)
    if not msgs:
        return None
    eff = np.array([_by_name(list(m.joint_names), m.effort, ACTUATED_PHYSICAL) for m in msgs])
    imp = np.array([_by_name(list(m.joint_names), m.switch_impulse, ACTUATED_PHYSICAL, 0.0)
                    if len(m.switch_impulse) else np.zeros(4) for m in msgs])
    return {"ns": ns, "t": ns * 1e-9, "effort": eff, "impulse": imp,
            "step": np.array([int(m.step_index) for m in msgs])}


def _walker_series(entries):
    ns, msgs = _sorted_unique(entries)
    if not msgs:
        return None

    def field_of(point, attr):
        return np.array([_by_name(list(m.joint_names), getattr(getattr(m, point), attr), ACTUATED_JOINTS)
                         for m in msgs])

    return {"ns": ns, "t": ns * 1e-9,
            "ref": field_of("reference", "positions"), "pos": field_of("feedback", "positions"),
            "vel": field_of("feedback", "velocities"), "err": field_of("error", "positions"),
            "effort": field_of("output", "effort"),
            "phase": np.array([float(m.phase) for m in msgs]),
            "step": np.array([int(m.step_index) for m in msgs]), "leg": [str(m.stance_leg) for m in msgs],
            "stride": np.array([float(m.stride_m) for m in msgs]),
            "period": np.array([float(m.period_s) for m in msgs]),
            "fallen": np.array([bool(m.fallen) for m in msgs]),
            "mode": [str(m.mode) for m in msgs], "reason": [str(m.reason) for m in msgs]}


def _at_or_before(ns_ref, ns):
    """Index of the last ns_ref <= ns (-1: none), vectorised over ns."""
    return np.searchsorted(ns_ref, ns, side="right") - 1


def _messages_helpers():
    """plan_from_msg / chain_state_from_joint_state (their module imports the biped_msgs
    Python package, not rclpy); None when that package is not importable."""
    try:
        from biped_planner.ros.messages import chain_state_from_joint_state, plan_from_msg
    except ImportError:
        return None, None
    return plan_from_msg, chain_state_from_joint_state


def _chain_of_joint_state(js, leg, helper):
    if helper is not None:
        return helper(js, leg)
    index = {n: i for i, n in enumerate(js.name)}
    pos = np.array([js.position[index[n]] for n in PHYSICAL_JOINTS])
    vel = np.array([js.velocity[index[n]] for n in PHYSICAL_JOINTS]) if len(js.velocity) == len(js.name) \
        else np.zeros(6)
    return physical_to_chain(pos, leg), physical_to_chain(vel, leg)


# ============================================================================ analysis
def analyze_bag(bag_path, out_dir, *, model=None, frame_period_s: float = 0.1) -> dict:
    """Analyse a recorded walk; write figures, ``report.md`` and ``report.json`` to out_dir.

    bag_path: a rosbag2 folder or a ``.mcap`` file. model: the BipedModel for the kinematics,
    the CoM, the mass of the COT and the R/K_T^2 weights of J_L (default: the nominal model).
    Returns the report (the content of report.json): "steps" (steps walked), "figures"
    (written files), "skipped_figures" (name -> why), "missing_topics", ... . Raises
    :class:`BagError` when the bag cannot be read at all."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = read_bag(bag_path)
    if model is None:
        from biped_planner.model.dynamics import default_model

        model = default_model()
    plan_from_msg, chain_helper = _messages_helpers()
    rep: dict = {"bag": str(bag_path), "files": data.files, "out_dir": str(out),
                 "topics": {t: data.counts.get(t, 0) for t in sorted(set(data.counts) | set(TOPICS))},
                 "types": dict(sorted(data.types.items())),
                 "missing_topics": [t for t in TOPICS if not data.messages.get(t)],
                 "problems": list(data.problems), "notes": [], "figures": [], "skipped_figures": {}}
    for t in rep["missing_topics"]:
        rep["notes"].append(f"{t}: {'not decodable' if data.counts.get(t) else 'not in the bag'}")
    if plan_from_msg is None:
        rep["notes"].append("biped_msgs is not importable: the plan is not re-evaluated "
                            "(its costs are read from the message)")

    js = _joint_series(data.messages.get(T_JOINTS, []), rep["problems"])
    contact = _contact_series(data.messages.get(T_CONTACT, []))
    cmd = _command_series(data.messages.get(T_COMMAND, []))
    walker = _walker_series(data.messages.get(T_WALKER, []))
    plans = [m for _, m in sorted(data.messages.get(T_PLAN, []), key=lambda e: e[0])]
    ctx = _Context(rep, model, js, contact, cmd, walker, plans, plan_from_msg, chain_helper)
    ctx.frame_period_s = float(frame_period_s)

    for section in (ctx.time_range, ctx.steps, ctx.fall, ctx.plans, ctx.tracking, ctx.chain_states,
                    ctx.energy_and_costs):
        try:
            section()
        except Exception as exc:                  # noqa: BLE001 - one bad section must not lose the report
            rep["problems"].append(f"{section.__name__}: {type(exc).__name__}: {exc}")

    figures = {"joint_tracking.png": ctx.fig_joint_tracking, "tracking_error.png": ctx.fig_tracking_error,
               "torques.png": ctx.fig_torques, "stick_figure.png": ctx.fig_stick,
               "paths.png": ctx.fig_paths, "steps.png": ctx.fig_steps}
    for name, draw in figures.items():
        why = _missing_for(FIGURES[name], data.messages)
        if why is None:
            try:
                why = draw(out / name)
            except Exception as exc:              # noqa: BLE001
                why = f"failed: {type(exc).__name__}: {exc}"
                rep["problems"].append(f"{name}: {why}")
        if why is None:
            rep["figures"].append(str(out / name))
        else:
            rep["skipped_figures"][name] = why

    rep = _clean(rep)
    (out / "report.json").write_text(json.dumps(rep, indent=1, allow_nan=False))
    (out / "report.md").write_text("\n".join(_markdown(rep)) + "\n")
    return rep


def _missing_for(needs, messages):
    missing = []
    for need in needs:
        alts = need if isinstance(need, tuple) else (need,)
        if not any(messages.get(t) for t in alts):
            missing.append(" or ".join(alts))
    return f"missing {', '.join(missing)}" if missing else None


class _Context:
    """The series of one bag and the report being filled; one method per section/figure."""

    def __init__(self, rep, model, js, contact, cmd, walker, plans, plan_from_msg, chain_helper):
        self.rep, self.model = rep, model
        self.js, self.contact, self.cmd, self.walker = js, contact, cmd, walker
        self.plan_msgs, self.plan_from_msg, self.chain_helper = plans, plan_from_msg, chain_helper
        self.strikes = []            # [{step_index, time_s, ns, ...}]
        self.step_start_ns = None    # start stamp of each step interval (first sample, then strikes)
        self.plan_info = []
        self.chain = None            # per joint_states sample: q (N,5), qd (N,5), leg, foot_x
        self.first_interval_complete = False
        self.frame_period_s = 0.1

    # ------------------------------------------------------------------ sections
    def time_range(self):
        ts = [s["t"] for s in (self.js, self.contact, self.cmd, self.walker) if s is not None and len(s["t"])]
        if ts:
            t0, t1 = min(float(t[0]) for t in ts), max(float(t[-1]) for t in ts)
            self.rep["time_range_s"] = [t0, t1]
            self.rep["duration_s"] = t1 - t0

    def steps(self):
        rep = self.rep
        src = next(((name, s) for name, s in ((T_CONTACT, self.contact), (T_WALKER, self.walker),
                                              (T_COMMAND, self.cmd)) if s is not None), (None, None))
        rep["steps"], rep["step_source"], rep["step_events"] = 0, src[0], []
        if src[1] is None:
            rep["notes"].append("no step information (no /biped/contact, /biped/walker_state or /biped/command)")
            return
        s = src[1]
        step = s["step"]
        change = np.flatnonzero(np.diff(step) != 0) + 1
        rep["first_step_index"], rep["final_step_index"] = int(step[0]), int(step[-1])
        rep["steps"] = int(step[-1] - step[0])
        has_x = src[0] == T_CONTACT
        x_prev = float(s["foot_x"][0]) if has_x else math.nan
        t_prev, complete_prev = float(s["t"][0]), int(step[0]) == 0
        if not complete_prev:
            rep["notes"].append(f"the bag starts in step {int(step[0])}: its first step interval is partial")
        for k in change:
            x = float(s["foot_x"][k]) if has_x else math.nan
            ev = {"step_index": int(step[k]), "time_s": float(s["t"][k]), "ns": int(s["ns"][k]),
                  "stance_leg": s["leg"][k] if "leg" in s else None,
                  "duration_s": float(s["t"][k]) - t_prev if complete_prev else math.nan,
                  "stance_foot_x_m": x, "stride_m": x - x_prev}
            self.strikes.append(ev)
            x_prev, t_prev, complete_prev = x, float(s["t"][k]), True
        self.step_start_ns = np.concatenate([[s["ns"][0]], [e["ns"] for e in self.strikes]]).astype(np.int64)
        self.first_interval_complete = int(step[0]) == 0
        rep["step_events"] = [{k: v for k, v in e.items() if k != "ns"} for e in self.strikes]
        dur = [e["duration_s"] for e in self.strikes if math.isfinite(e["duration_s"])]
        strides = [e["stride_m"] for e in self.strikes if math.isfinite(e["stride_m"])]
        rep["mean_step_duration_s"] = float(np.mean(dur)) if dur else math.nan
        rep["mean_stride_m"] = float(np.mean(strides)) if strides else math.nan
        if has_x:
            rep["distance_m"] = float(s["foot_x"][-1] - s["foot_x"][0])
        if len(self.strikes) and dur:
            span = self.strikes[-1]["time_s"] - (self.strikes[0]["time_s"] - self.strikes[0]["duration_s"])
            rep["mean_speed_mps"] = float(np.nansum(strides) / span) if span > 0 and strides else math.nan

    def fall(self):
        rep = self.rep
        rep["fell"], rep["fall"] = False, None
        if self.contact is not None:
            idx = np.flatnonzero(self.contact["fallen"])
            if len(idx):
                k = int(idx[0])
                rep["fell"] = True
                rep["fall"] = {"time_s": float(self.contact["t"][k]), "step_index": int(self.contact["step"][k]),
                               "reason": self.contact["reason"][k] or "(no reason given)", "source": T_CONTACT}
        elif self.walker is not None:
            idx = np.flatnonzero(self.walker["fallen"])
            if len(idx):
                k = int(idx[0])
                reason = next((r for r in self.walker["reason"][k:] if r), "") or "(no reason given)"
                rep["fell"] = True
                rep["fall"] = {"time_s": float(self.walker["t"][k]), "step_index": int(self.walker["step"][k]),
                               "reason": reason.removeprefix("robot fell: "), "source": T_WALKER}
        else:
            rep["fell"] = None
            rep["notes"].append("falls: unknown (no /biped/contact or /biped/walker_state)")
        if self.walker is not None:
            modes = sorted(set(self.walker["mode"]))
            rep["controller_modes"] = modes
            if "safe" in modes:
                k = self.walker["mode"].index("safe")
                rep["notes"].append(f"the controller went to safe mode at t = {self.walker['t'][k]:.3f} s: "
                                    f"{self.walker['reason'][k]}")

    def plans(self):
        rep = self.rep
        infos = []
        for m in self.plan_msgs:
            info = {"request_id": str(m.request_id), "success": bool(m.success), "message": str(m.message),
                    "stamp_s": _stamp_ns(m) * 1e-9, "stride_m": float(m.stride_m), "period_s": float(m.period_s),
                    "impulse_weight": float(m.impulse_weight), "cost": float(m.cost),
                    "cost_continuous": float(m.cost_continuous), "cost_impulse": float(m.cost_impulse),
                    "impulse_torques": [float(x) for x in m.impulse_torques], "_msg": m}
            if m.success and self.plan_from_msg is not None:
                try:
                    info.update(self._plan_numbers(m))
                except Exception as exc:          # noqa: BLE001
                    rep["problems"].append(f"plan {info['request_id']!r}: not evaluable ({exc})")
            infos.append(info)
        self.plan_info = [i for i in infos if i["success"]]
        rep["plans"] = [{k: v for k, v in i.items() if k != "_msg"} for i in infos]
        if not self.plan_msgs:
            rep["notes"].append("no /biped/gait_plan: no comparison with the plan, J_H without W")

    def _plan_numbers(self, msg) -> dict:
        plan = self.plan_from_msg(msg, self.model)
        t = plan.sample_times(2000.0)
        ev = plan.evaluate(t)
        tau, qd = ev["tau"][:, 1:5], ev["qd"][:, 1:5]
        power = tau * qd
        work = float(np.sum(_trapz(np.maximum(power, 0.0), t)))
        jl = float(_trapz((self.model.r_over_kt2 * tau ** 2).sum(axis=1), t))
        mg = self.model.total_mass * self.model.gravity
        return {"positive_work_per_step_j": work,
                "net_work_per_step_j": float(np.sum(_trapz(power, t))),
                "cost_of_transport": work / (mg * plan.spec.stride_m),
                "cost_continuous_resampled": jl}

    def _plan_for(self, ns) -> dict | None:
        """The plan in use at stamp ns: the walker state's stride picks it when there are
        several; else the latest plan stamped at or before ns (else the first)."""
        if not self.plan_info:
            return None
        if len(self.plan_info) == 1:
            return self.plan_info[0]
        if self.walker is not None:
            k = max(0, int(_at_or_before(self.walker["ns"], ns)))
            stride = self.walker["stride"][k]
            d = [abs(p["stride_m"] - stride) for p in self.plan_info]
            best = min(d)
            return [p for p, di in zip(self.plan_info, d) if di == best][-1]
        before = [p for p in self.plan_info if p["stamp_s"] * 1e9 <= ns]
        return before[-1] if before else self.plan_info[0]

    def tracking(self):
        w = self.walker
        if w is None:
            self.rep["tracking"] = None
            return
        ok = np.isfinite(w["err"]).all(axis=1) & np.array([m == "walking" for m in w["mode"]])
        e = w["err"][ok]
        self.rep["tracking"] = {
            "joints": list(ACTUATED_JOINTS), "samples": int(ok.sum()), "source": f"{T_WALKER} error.positions",
            "rms_error_rad": dict(zip(ACTUATED_JOINTS, np.sqrt(np.mean(e ** 2, axis=0)).tolist()))
            if len(e) else None,
            "max_abs_error_rad": dict(zip(ACTUATED_JOINTS, np.max(np.abs(e), axis=0).tolist())) if len(e) else None}

    def chain_states(self):
        """Chain q, qd of each /joint_states sample, with the stance leg and foot x in force."""
        js, c = self.js, self.contact
        if js is None:
            return
        if c is not None:
            k = _at_or_before(c["ns"], js["ns"])
            ok = k >= 0
            legs = [c["leg"][i] if i >= 0 else None for i in k]
            foot = np.where(ok, c["foot_x"][np.maximum(k, 0)], math.nan)
        elif self.walker is not None:
            k = _at_or_before(self.walker["ns"], js["ns"])
            ok = k >= 0
            legs = [self.walker["leg"][i] if i >= 0 else None for i in k]
            foot = np.full(len(k), math.nan)
        else:
            return
        q = np.full((len(legs), 5), math.nan)
        qd = np.full((len(legs), 5), math.nan)
        for i, (m, leg) in enumerate(zip(js["msgs"], legs)):
            if leg in ("left", "right"):
                q[i], qd[i] = _chain_of_joint_state(m, leg, self.chain_helper)
        self.chain = {"ns": js["ns"], "t": js["t"], "q": q, "qd": qd, "leg": legs, "foot_x": foot}

    def _efforts(self):
        """(source text, ns, chain efforts (N,4), chain measured rates (N,4)) or None."""
        if self.cmd is not None and self.chain is not None:
            ns = self.cmd["ns"]
            k = np.searchsorted(self.chain["ns"], ns)
            k = np.minimum(k, len(self.chain["ns"]) - 1)
            exact = self.chain["ns"][k] == ns
            if exact.mean() > 0.9:
                u = np.full((len(ns), 4), math.nan)
                for i in np.flatnonzero(exact):
                    leg = self.chain["leg"][k[i]]
                    if leg in ("left", "right"):
                        u[i] = actuated_to_chain(self.cmd["effort"][i], leg)
                rates = np.where(exact[:, None], self.chain["qd"][k, 1:5], math.nan)
                good = np.isfinite(u).all(axis=1) & np.isfinite(rates).all(axis=1)
                return (f"{T_COMMAND} effort (held over each control period) x measured rates of {T_JOINTS}",
                        ns[good], u[good], rates[good])
            self.rep["notes"].append(f"{T_COMMAND} stamps do not match {T_JOINTS}: efforts from {T_WALKER}")
        if self.walker is not None:
            w = self.walker
            good = np.isfinite(w["effort"]).all(axis=1) & np.isfinite(w["vel"]).all(axis=1)
            return (f"{T_WALKER} output.effort (held over each control period) x feedback.velocities "
                    f"(the measured rates)", w["ns"][good], w["effort"][good], w["vel"][good])
        return None

    def energy_and_costs(self):
        rep = self.rep
        rep["energy"], rep["costs"] = None, None
        eff = self._efforts()
        if eff is None:
            rep["notes"].append("energy, COT, J_L: skipped (need /biped/command with /joint_states, "
                                "or /biped/walker_state)")
        else:
            self._energy(*eff)
        self._impulses()

    def _step_of(self, ns):
        """Step interval of each stamp (0 = the bag's first interval), -1 before it."""
        if self.step_start_ns is None:
            return np.zeros(len(ns), int)
        return np.searchsorted(self.step_start_ns, ns, side="right") - 1

    def _complete_steps(self) -> list[int]:
        """Step intervals that are whole steps: between two strikes (and the first one if the
        bag starts at step 0)."""
        n = len(self.strikes)
        return [i for i in range(n) if i > 0 or self.first_interval_complete]

    def _energy(self, source, ns, u, rates):
        rep, model = self.rep, self.model
        dt = np.diff(ns) * 1e-9
        u, rates, ns0 = u[:-1], rates[:-1], ns[:-1]      # sample k holds over [t_k, t_k+1)
        power = u * rates
        pos = np.maximum(power, 0.0).sum(axis=1) * dt
        net = power.sum(axis=1) * dt
        jl = (model.r_over_kt2 * u ** 2).sum(axis=1) * dt
        step = self._step_of(ns0)
        n_int = (len(self.strikes) + 1) if self.step_start_ns is not None else 1
        per = lambda v: [float(v[step == i].sum()) for i in range(n_int)]
        pos_s, net_s, jl_s = per(pos), per(net), per(jl)
        complete = self._complete_steps()
        strides = [self.strikes[i]["stride_m"] for i in complete]
        mg = model.total_mass * model.gravity
        work_c = float(sum(pos_s[i] for i in complete))
        dist_c = float(np.nansum(strides)) if strides else math.nan
        rep["energy"] = {
            "source": source, "mass_kg": model.total_mass,
            "positive_work_per_step_j": [pos_s[i] for i in complete],
            "net_work_per_step_j": [net_s[i] for i in complete],
            "mean_positive_work_per_step_j": float(np.mean([pos_s[i] for i in complete])) if complete else math.nan,
            "total_positive_work_j": float(pos.sum()), "total_net_work_j": float(net.sum()),
            "distance_m": dist_c,
            "cost_of_transport": work_c / (mg * dist_c) if complete and dist_c > 0 else math.nan,
            "cot_definition": "positive mechanical work of the actuated joints over the complete steps "
                              "/ (m g distance of those steps); switch impulses not included",
        }
        plan = self._plan_for(int(ns[0])) if len(ns) else None
        if plan is not None and "cost_of_transport" in plan:
            rep["energy"]["plan_positive_work_per_step_j"] = plan["positive_work_per_step_j"]
            rep["energy"]["plan_cost_of_transport"] = plan["cost_of_transport"]
        plans = [self._plan_for(int(self.step_start_ns[i])) if self.step_start_ns is not None else plan
                 for i in complete]
        plan_jl = [p["cost_continuous"] if p else math.nan for p in plans]
        jl_c = [jl_s[i] for i in complete]
        costs = rep.setdefault("costs", {}) or {}
        costs.update({
            "effort_source": source,
            "J_L_definition": "integral of sum_i r_i u_i^2 dt (r_i = R/K_T^2 of the model)",
            "J_L_total": float(jl.sum()),
            "J_L_per_step": jl_c, "plan_J_L_per_step": plan_jl,
            "J_L_per_step_mean": float(np.mean(jl_c)) if jl_c else math.nan,
            "plan_J_L": _nanmean(plan_jl) if plan_jl else (plan["cost_continuous"] if plan else math.nan),
            "complete_steps": len(complete),
        })
        if jl_c and math.isfinite(costs["plan_J_L"]) and costs["plan_J_L"] != 0:
            costs["J_L_ratio"] = costs["J_L_per_step_mean"] / costs["plan_J_L"]
        rep["costs"] = costs
        self.power = {"ns": ns0, "power": power}

    def _impulses(self):
        rep, cmd = self.rep, self.cmd
        costs = rep.get("costs") or {}
        if cmd is None or not self.strikes:
            if cmd is None:
                rep["notes"].append(f"J_H: skipped (no {T_COMMAND})")
            rep["costs"] = costs or None
            return
        sq, jh, plan_jh, w_used, du_chain, du_err, work = [], [], [], [], [], [], []
        for ev in self.strikes:
            k = int(_at_or_before(cmd["ns"], ev["ns"] - 1))       # last command before the strike
            if k < 0:
                continue
            du = cmd["impulse"][k]
            sq.append(float(np.sum(du ** 2)))
            plan = self._plan_for(int(cmd["ns"][k]))
            W = plan["impulse_weight"] if plan else math.nan
            w_used.append(W)
            jh.append(W * sq[-1])
            plan_jh.append(plan["cost_impulse"] if plan else math.nan)
            if self.contact is not None:
                j = int(_at_or_before(self.contact["ns"], int(cmd["ns"][k])))
                if j >= 0:
                    c = actuated_to_chain(du, self.contact["leg"][j])
                    du_chain.append(c.tolist())
                    if plan and len(plan["impulse_torques"]) == 4:
                        du_err.append(float(np.max(np.abs(c - np.array(plan["impulse_torques"])))))
            if self.js is not None:                       # work of the impulse, estimated
                i1 = int(_at_or_before(self.js["ns"], ev["ns"]))
                if i1 >= 1 and self.js["ns"][i1] == ev["ns"]:
                    act = [PHYSICAL_JOINTS.index(n) for n in ACTUATED_PHYSICAL]
                    qd0, qd1 = self.js["vel"][i1 - 1, act], self.js["vel"][i1, act]
                    work.append(float(np.sum(du * 0.5 * (qd0 + qd1))))
        plan0 = self.plan_info[0] if self.plan_info else None
        costs.update({
            "J_H_definition": "W sum_i du_i^2 at each heel strike, du = switch_impulse of the command in force",
            "impulse_weight": w_used[0] if w_used else (plan0["impulse_weight"] if plan0 else math.nan),
            "sum_du_squared_per_switch": sq, "J_H_per_switch": jh,
            "J_H_per_switch_mean": float(np.mean(jh)) if jh else math.nan,
            "plan_J_H_per_switch": plan_jh,
            "plan_J_H": _nanmean(plan_jh) if plan_jh else (plan0["cost_impulse"] if plan0 else math.nan),
            "switch_impulses_chain_nms": du_chain,
        })
        if du_err:
            costs["max_abs_impulse_minus_plan_nms"] = max(du_err)
        if jh and math.isfinite(costs["plan_J_H"]) and costs["plan_J_H"] != 0:
            costs["J_H_ratio"] = costs["J_H_per_switch_mean"] / costs["plan_J_H"]
        if work:
            costs["impulse_work_per_switch_j"] = work
            costs["impulse_work_note"] = ("du . (qd_before + qd_after)/2 with the /joint_states rates of the "
                                          "samples around the strike (the one before is up to a period early)")
        if "J_L_per_step_mean" in costs and jh:
            costs["J_per_step"] = costs["J_L_per_step_mean"] + costs["J_H_per_switch_mean"]
            costs["plan_J"] = costs.get("plan_J_L", math.nan) + costs["plan_J_H"]
        rep["costs"] = costs

    # ------------------------------------------------------------------ figures
    def _strike_lines(self, ax):
        for ev in self.strikes:
            ax.axvline(ev["time_s"], color="0.8", lw=0.6, zorder=0)

    def fig_joint_tracking(self, path):
        w = self.walker
        fig, axes = _figure(4, 1, (9, 8), sharex=True)
        for i, (ax, name) in enumerate(zip(axes, ACTUATED_JOINTS)):
            self._strike_lines(ax)
            ax.plot(w["t"], np.degrees(w["ref"][:, i]), "--", color="k", lw=1.0, label="planned (reference)")
            ax.plot(w["t"], np.degrees(w["pos"][:, i]), color="C0", lw=1.0, label="actual (feedback)")
            ax.set_ylabel(f"{name} (deg)")
        axes[0].legend(loc="upper right", fontsize=8)
        axes[0].set_title("Planned vs actual actuated joint angles (chain joints of the stance leg)")
        axes[-1].set_xlabel("time (s)")
        return _save(fig, path)

    def fig_tracking_error(self, path):
        w = self.walker
        fig, axes = _figure(1, 1, (9, 4))
        ax = axes[0]
        self._strike_lines(ax)
        tr = self.rep.get("tracking") or {}
        rms = tr.get("rms_error_rad") or {}
        for i, name in enumerate(ACTUATED_JOINTS):
            r = rms.get(name, math.nan)
            ax.plot(w["t"], np.degrees(w["err"][:, i]), lw=0.9, label=f"{name} (RMS {np.degrees(r):.3g} deg)")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("error = actual - reference (deg)")
        ax.set_title("Tracking error")
        ax.legend(fontsize=8)
        return _save(fig, path)

    def fig_torques(self, path):
        fig, axes = _figure(1, 1, (9, 4))
        ax = axes[0]
        self._strike_lines(ax)
        lim = float(self.model.effort_limit)
        if self.walker is not None:
            w = self.walker
            for i, name in enumerate(ACTUATED_JOINTS):
                ax.plot(w["t"], w["effort"][:, i], lw=0.9, label=name)
            ax.set_title(f"Joint torques ({T_WALKER} output effort, chain joints)")
        else:
            c = self.cmd
            for i, name in enumerate(ACTUATED_PHYSICAL):
                ax.plot(c["t"], c["effort"][:, i], lw=0.9, label=name)
            ax.set_title(f"Joint torques ({T_COMMAND} effort, physical joints; no {T_WALKER})")
        peak = np.nanmax(np.abs(self.walker["effort"] if self.walker is not None else self.cmd["effort"]))
        if peak > 0.5 * lim:                       # the effort limit, when it matters
            for s in (-lim, lim):
                ax.axhline(s, color="r", lw=0.6, ls=":")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("torque (N m)")
        ax.legend(fontsize=8)
        return _save(fig, path)

    def _world_points(self):
        """Chain points (2, N, 6) in the world frame, CoM (2, N); rows with a state only.
        Computed once (the stick figure and the paths both use them)."""
        if not hasattr(self, "_world_points_cache"):
            self._world_points_cache = self._compute_world_points()
        return self._world_points_cache

    def _compute_world_points(self):
        if self.chain is None:
            raise ValueError("no chain state")
        ok = np.isfinite(self.chain["q"]).all(axis=1) & np.isfinite(self.chain["foot_x"])
        if not ok.any():
            return None
        idx = np.flatnonzero(ok)
        q = self.chain["q"][idx]
        n = len(idx)
        P = np.asarray(self.model.points.map(n)(q.T), float).reshape(2, n, 6)
        C = np.asarray(self.model.com.map(n)(q.T), float).reshape(2, n)
        off = self.chain["foot_x"][idx]
        P[0] += off[:, None]
        C[0] += off
        return idx, P, C

    def fig_stick(self, path):
        wp = self._world_points()
        if wp is None:
            return "no joint state with a known stance leg and stance foot position"
        idx, P, _ = wp
        t = self.chain["t"][idx]
        legs = [self.chain["leg"][i] for i in idx]
        frames = np.unique(np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, self.frame_period_s)))
        frames = frames[frames < len(t)]
        # sized by the walk (equal axes): a short walk gets a narrow figure, not white margins
        span_x = float(np.ptp(P[0, frames])) + 0.2
        span_z = max(float(np.max(P[1, frames])), 0.3) + 0.05
        fig, axes = _figure(1, 1, (float(np.clip(1.5 + 3.0 * span_x / span_z, 6.0, 16.0)), 4.2))
        ax = axes[0]
        color = {"left": "C0", "right": "C3"}
        other = {"left": "right", "right": "left"}
        for n, f in enumerate(frames):
            a = 0.25 + 0.75 * n / max(1, len(frames) - 1)
            x, z = P[0, f], P[1, f]
            st, sw = legs[f], other[legs[f]]
            ax.plot(x[[0, 1, 2]], z[[0, 1, 2]], color=color[st], alpha=a, lw=1.2)
            ax.plot(x[[2, 4, 5]], z[[2, 4, 5]], color=color[sw], alpha=a, lw=1.2)
            ax.plot(x[[2, 3]], z[[2, 3]], color="k", alpha=a, lw=1.6)
        for ev in self.strikes:
            if math.isfinite(ev["stance_foot_x_m"]):
                ax.plot(ev["stance_foot_x_m"], 0.0, "k^", ms=4)
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.set_title(f"Actual walk from {T_JOINTS} + {T_CONTACT}: a frame every {self.frame_period_s:g} s\n"
                     f"(left leg blue, right leg red, torso black; later = darker)", fontsize=10)
        return _save(fig, path)

    def fig_paths(self, path):
        wp = self._world_points()
        if wp is None:
            return "no joint state with a known stance leg and stance foot position"
        idx, P, C = wp
        t = self.chain["t"][idx]
        fig, axes = _figure(2, 1, (11, 6))
        ax = axes[0]
        ax.plot(P[0, :, 2], P[1, :, 2], color="C0", lw=1.0, label="waist (hip)")
        ax.plot(C[0], C[1], color="C1", lw=1.0, label="centre of mass")
        feet = [e["stance_foot_x_m"] for e in self.strikes if math.isfinite(e["stance_foot_x_m"])]
        ax.plot(feet, np.zeros(len(feet)), "k^", ms=4, label="footholds")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.set_title("Waist and CoM paths in the world frame")
        ax.legend(fontsize=8)
        ax = axes[1]
        self._strike_lines(ax)
        ax.plot(t, P[0, :, 2], color="C0", lw=1.0, label="waist x")
        ax.plot(t, C[0], color="C1", lw=1.0, label="CoM x")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("x (m)")
        ax.legend(fontsize=8)
        return _save(fig, path)

    def fig_steps(self, path):
        if not self.strikes:
            return "no step change in the bag"
        n = [e["step_index"] for e in self.strikes]
        fig, axes = _figure(2, 1, (8, 6), sharex=True)
        plan = self._plan_for(int(self.step_start_ns[0]))
        axes[0].plot(n, [e["duration_s"] for e in self.strikes], "o-", color="C0", label="actual")
        axes[0].set_ylabel("step duration (s)")
        axes[0].set_title("Steps: duration (strike to strike) and stride (change of stance_foot_x_m)")
        axes[1].plot(n, [e["stride_m"] for e in self.strikes], "o-", color="C2", label="actual")
        axes[1].set_ylabel("stride (m)")
        axes[1].set_xlabel("step index (after the strike)")
        if plan:
            axes[0].axhline(plan["period_s"], color="k", ls="--", lw=0.8, label="plan t_f")
            axes[1].axhline(plan["stride_m"], color="k", ls="--", lw=0.8, label="plan S")
            axes[0].legend(fontsize=8)
            axes[1].legend(fontsize=8)
        axes[1].xaxis.get_major_locator().set_params(integer=True)
        return _save(fig, path)


# ============================================================================ helpers
def _nanmean(values) -> float:
    v = np.asarray(values, float)
    return float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else math.nan


def _trapz(y, t):
    y = np.asarray(y, float)
    dt = np.diff(t)
    mid = 0.5 * (y[1:] + y[:-1])
    return np.tensordot(dt, mid, axes=(0, 0))


def _figure(rows, cols, size, sharex=False):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False).ravel()
    return fig, list(axes)


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return None


def _clean(x):
    """JSON-ready: numpy scalars to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def _f(x, fmt=".4g", unit=""):
    return "n/a" if x is None else f"{x:{fmt}}{unit}"


def summary_lines(rep: dict) -> list[str]:
    """A few lines for a terminal (the CLI)."""
    lines = [f"steps {rep.get('steps', 0)}" + (f", FELL at t = {_f(rep['fall']['time_s'], '.3f')} s: "
                                              f"{rep['fall']['reason']}" if rep.get("fell") else
                                              (", no fall" if rep.get("fell") is False else ", falls unknown"))]
    tr = rep.get("tracking") or {}
    if tr.get("rms_error_rad"):
        lines.append("RMS tracking error (deg): " + ", ".join(
            f"{k} {_f(None if v is None else math.degrees(v), '.3g')}" for k, v in tr["rms_error_rad"].items()))
    c = rep.get("costs") or {}
    if "J_L_per_step_mean" in c:
        lines.append(f"J_L per step {_f(c.get('J_L_per_step_mean'))} (plan {_f(c.get('plan_J_L'))})")
    if "J_H_per_switch_mean" in c:
        lines.append(f"J_H per switch {_f(c.get('J_H_per_switch_mean'))} (plan {_f(c.get('plan_J_H'))})")
    e = rep.get("energy") or {}
    if e:
        lines.append(f"positive work per step {_f(e.get('mean_positive_work_per_step_j'))} J, "
                     f"COT {_f(e.get('cost_of_transport'))} (plan {_f(e.get('plan_cost_of_transport'))})")
    lines.append(f"figures: {len(rep.get('figures', []))} written, {len(rep.get('skipped_figures', {}))} skipped")
    for t in rep.get("missing_topics", []):
        lines.append(f"missing: {t}")
    return lines


def _markdown(rep: dict) -> list[str]:
    L = ["# Run analysis", "", f"Bag: `{rep['bag']}`", ""]
    tr = rep.get("time_range_s")
    if tr:
        L.append(f"Sim time {tr[0]:.3f} – {tr[1]:.3f} s ({rep['duration_s']:.3f} s).")
        L.append("")
    L += ["## Topics", "", "| topic | messages | type |", "|---|---:|---|"]
    for t, n in rep["topics"].items():
        L.append(f"| `{t}` | {n} | {rep['types'].get(t, '')} |")
    L.append("")
    if rep["missing_topics"]:
        L.append("**Missing:** " + ", ".join(f"`{t}`" for t in rep["missing_topics"]) + ".")
        L.append("")
    L += ["## Steps and falls", ""]
    L.append(f"Steps walked: **{rep.get('steps', 0)}** (from `{rep.get('step_source')}`); "
             f"mean duration {_f(rep.get('mean_step_duration_s'), '.4f', ' s')}, "
             f"mean stride {_f(rep.get('mean_stride_m'), '.4f', ' m')}, "
             f"distance {_f(rep.get('distance_m'), '.4f', ' m')}, "
             f"mean speed {_f(rep.get('mean_speed_mps'), '.4f', ' m/s')}.")
    L.append("")
    if rep.get("fell"):
        f = rep["fall"]
        L.append(f"**FALL** at t = {_f(f['time_s'], '.3f')} s in step {f['step_index']}: {f['reason']} "
                 f"(from `{f['source']}`).")
    elif rep.get("fell") is False:
        L.append("No fall.")
    else:
        L.append("Falls: unknown (no contact or walker state).")
    L.append("")
    if rep.get("step_events"):
        L += ["| step | time (s) | duration (s) | stance foot x (m) | stride (m) |", "|---:|---:|---:|---:|---:|"]
        for e in rep["step_events"]:
            L.append(f"| {e['step_index']} | {_f(e['time_s'], '.4f')} | {_f(e['duration_s'], '.4f')} | "
                     f"{_f(e['stance_foot_x_m'], '.4f')} | {_f(e['stride_m'], '.4f')} |")
        L.append("")
    L += ["## Tracking", ""]
    t = rep.get("tracking")
    if t and t.get("rms_error_rad"):
        L += [f"From `{t['source']}` ({t['samples']} samples in walking mode).", "",
              "| joint | RMS error (deg) | max abs error (deg) |", "|---|---:|---:|"]
        for j in t["joints"]:
            r, m = t["rms_error_rad"][j], t["max_abs_error_rad"][j]
            L.append(f"| {j} | {_f(None if r is None else math.degrees(r), '.4g')} | "
                     f"{_f(None if m is None else math.degrees(m), '.4g')} |")
    else:
        L.append(f"Skipped: no `{T_WALKER}`.")
    L.append("")
    L += ["## Energy and cost of transport", ""]
    e = rep.get("energy")
    if e:
        L += [f"Efforts: {e['source']}.", "",
              f"Positive work per complete step: {_f(e['mean_positive_work_per_step_j'], '.4g', ' J')} "
              f"(plan {_f(e.get('plan_positive_work_per_step_j'), '.4g', ' J')}); per step: "
              + ", ".join(_f(x, ".4g") for x in e["positive_work_per_step_j"]) + " J.", "",
              f"Cost of transport: **{_f(e['cost_of_transport'], '.4g')}** "
              f"(plan {_f(e.get('plan_cost_of_transport'), '.4g')}), m = {e['mass_kg']:g} kg, "
              f"distance {_f(e['distance_m'], '.4g', ' m')}; {e['cot_definition']}."]
    else:
        L.append("Skipped (no efforts with joint rates).")
    L.append("")
    L += ["## Costs: the run against the plan", ""]
    c = rep.get("costs")
    if c:
        L += ["| | run | plan |", "|---|---:|---:|"]
        if "J_L_per_step_mean" in c:
            L.append(f"| J_L per step (N² m² s) | {_f(c['J_L_per_step_mean'])} | {_f(c.get('plan_J_L'))} |")
        if "J_H_per_switch_mean" in c:
            L.append(f"| J_H per switch | {_f(c['J_H_per_switch_mean'])} | {_f(c.get('plan_J_H'))} |")
        if "J_per_step" in c:
            L.append(f"| J per step | {_f(c['J_per_step'])} | {_f(c.get('plan_J'))} |")
        L.append("")
        if "J_L_definition" in c:
            L.append(f"J_L = {c['J_L_definition']}; efforts: {c['effort_source']}; over "
                     f"{c['complete_steps']} complete step(s): " + ", ".join(_f(x) for x in c["J_L_per_step"])
                     + f"; whole bag {_f(c['J_L_total'])}.")
        if "J_H_definition" in c:
            L.append(f"J_H = {c['J_H_definition']}; W = {_f(c.get('impulse_weight'), 'g')}; per switch: "
                     + ", ".join(_f(x) for x in c["J_H_per_switch"]) + "; sum du² per switch: "
                     + ", ".join(_f(x) for x in c["sum_du_squared_per_switch"]) + " (N m s)².")
        if "impulse_work_per_switch_j" in c:
            L.append("Work of the switch impulses (estimate, not in the COT): "
                     + ", ".join(_f(x) for x in c["impulse_work_per_switch_j"]) + f" J ({c['impulse_work_note']}).")
    else:
        L.append("Skipped.")
    L.append("")
    if rep.get("plans"):
        L += ["## Plans in the bag", "", "| request | success | S (m) | t_f (s) | W | J | J_L | J_H |",
              "|---|---|---:|---:|---:|---:|---:|---:|"]
        for p in rep["plans"]:
            L.append(f"| {p['request_id'] or '(none)'} | {p['success']} | {_f(p['stride_m'], 'g')} | "
                     f"{_f(p['period_s'], 'g')} | {_f(p['impulse_weight'], 'g')} | {_f(p['cost'])} | "
                     f"{_f(p['cost_continuous'])} | {_f(p['cost_impulse'])} |")
        L.append("")
    L += ["## Figures", ""]
    for f in rep["figures"]:
        L.append(f"- [{Path(f).name}]({Path(f).name})")
    for name, why in rep["skipped_figures"].items():
        L.append(f"- {name}: **skipped**, {why}")
    L.append("")
    if rep["notes"] or rep["problems"]:
        L += ["## Notes", ""] + [f"- {n}" for n in rep["notes"]] + [f"- problem: {p}" for p in rep["problems"]]
    return L
