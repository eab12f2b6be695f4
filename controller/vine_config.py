"""Checks of controller.json and program.json on the device, and the values it will apply.

Runs under MicroPython (floats are single precision on the RP2040) and CPython. Every check
raises ``ProtoError(17 | 18, message)``; a message names the field, the value, the rule and
what would be valid, so the host can show it unchanged.
"""

from vine_proto import ProtoError

CONFIG_SCHEMA = "vinedesign.controller"
PROGRAM_SCHEMA = "vinedesign.program"
CONFIG_SCHEMA_VERSION = 1
PROGRAM_SCHEMA_VERSION = 1

# The wrinkle cycle, in the order of the paper (section III-B): compensate, induce and bond,
# retract, then advance the roller so the fold passes the nip.
CYCLE_STATES = ("compensate", "induce", "bond", "retract", "advance")
# Inducer sets: each has an inducer servo (support arms and, through the linkage, the bonding
# arm), two compensation servos and two tapes. The top set is today's end device; its tapes
# ``left``/``right`` are the sides of planar programs. The bottom set (tape.layers = "both") is
# the top one mirrored through the nip plane; a configuration has it when ``servos`` has its servos.
SETS = ("top", "bottom")
SET_SERVOS = {"top": ("inducer", "compensation_left", "compensation_right"),
              "bottom": ("inducer_bottom", "compensation_lower_left", "compensation_lower_right")}
SET_TAPES = {"top": ("left", "right"), "bottom": ("lower_right", "lower_left")}
SERVO_NAMES = SET_SERVOS["top"]  # the servos every configuration has
ALL_SERVOS = SET_SERVOS["top"] + SET_SERVOS["bottom"]
OTHER_PINS = ("motor_pwm", "motor_dir", "encoder_a", "encoder_b")
SIDES = ("left", "right")
# Without a ``tapes`` table: the top set's two tapes; a wrinkle on one side is compensated by
# the arm over the other tape (paper, section III-B step 1).
DEFAULT_TAPES = {"left": {"set": "top", "compensation_servo": "compensation_right"},
                 "right": {"set": "top", "compensation_servo": "compensation_left"}}
MAX_PROGRAM_STEPS = 1000
ABS_PULSE_MIN_US = 200.0
ABS_PULSE_MAX_US = 3000.0


def _bad(field, value, rule, valid):
    raise ProtoError(18, "%s = %r: %s; valid: %s" % (field, value, rule, valid))


def _obj(doc, field):
    v = doc.get(field.split(".")[-1]) if isinstance(doc, dict) else None
    if not isinstance(v, dict):
        _bad(field, v, "must be an object", "a JSON object")
    return v


def _num(d, key, field, lo, hi, lo_open=False):
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        _bad(field, v, "must be a number", "a number in [%g, %g]" % (lo, hi))
    v = float(v)
    if v != v or v < lo or v > hi or (lo_open and v == lo):
        _bad(field, v, "out of range", "a number in %s%g, %g]" % ("(" if lo_open else "[", lo, hi))
    return v


def _int(d, key, field, lo, hi):
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, int):
        _bad(field, v, "must be an integer", "an integer in [%d, %d]" % (lo, hi))
    if v < lo or v > hi:
        _bad(field, v, "out of range", "an integer in [%d, %d]" % (lo, hi))
    return v


def _schema(doc, name, version, what):
    if not isinstance(doc, dict):
        raise ProtoError(17, "%s must be a JSON object" % what)
    if doc.get("schema") != name:
        raise ProtoError(17, "%s schema %r is not %r" % (what, doc.get("schema"), name))
    v = doc.get("schema_version")
    if v != version:
        raise ProtoError(17, "%s schema_version %r is not supported: device supports %d"
                         % (what, v, version))


def pwm_slice(gpio):
    """RP2040 PWM slice and channel (0 = A, 1 = B) of a GPIO number."""
    return (gpio >> 1) & 7, gpio & 1


def mm_to_counts(mm, mm_per_count):
    """Encoder counts for a feed length in millimetres, rounded to the nearest count."""
    return int(mm / mm_per_count + 0.5)


def us_to_ns(us):
    """Pulse width in whole nanoseconds, as written with ``PWM.duty_ns``."""
    return int(us * 1000.0 + 0.5)


def check_config(doc):
    """Validate a parsed controller.json; return the dict of values the device will apply."""
    _schema(doc, CONFIG_SCHEMA, CONFIG_SCHEMA_VERSION, "config")
    pins = _obj(doc, "pins")
    pwm = _obj(doc, "pwm")
    rng = _obj(doc, "servo_range")
    servos = _obj(doc, "servos")
    roller = _obj(doc, "roller")
    motion = _obj(doc, "motion")
    turn = _obj(doc, "turn")
    limits = _obj(doc, "limits")
    prov = doc.get("provenance")
    design_hash = prov.get("design_hash") if isinstance(prov, dict) else None
    if not isinstance(design_hash, str):
        _bad("provenance.design_hash", design_hash, "must be a string", "the design hash of the parts manifest")

    for name in servos:
        if name not in ALL_SERVOS:
            _bad("servos." + name, "{...}", "unknown servo", ", ".join(ALL_SERVOS))
    sets = ["top"]
    bottom = [n for n in SET_SERVOS["bottom"] if n in servos]
    if bottom:
        if len(bottom) != len(SET_SERVOS["bottom"]):
            missing = [n for n in SET_SERVOS["bottom"] if n not in servos]
            _bad("servos." + missing[0], None, "the bottom inducer set needs all its servos",
                 ", ".join(SET_SERVOS["bottom"]))
        sets.append("bottom")
    names = ()
    for st in sets:
        names += SET_SERVOS[st]

    servo_hz = _num(pwm, "servo_freq_hz", "pwm.servo_freq_hz", 40.0, 400.0)
    motor_hz = _num(pwm, "motor_freq_hz", "pwm.motor_freq_hz", 100.0, 100000.0)

    used = {}
    gpio = {}
    for name in tuple("servo_" + s for s in names) + OTHER_PINS:
        g = _int(pins, name, "pins." + name, 0, 29)
        if g in used:
            _bad("pins." + name, g, "GPIO already used by pins." + used[g], "a GPIO 0..29 not used by another output")
        used[g] = name
        gpio[name] = g
    # Both channels of an RP2040 PWM slice share one frequency; GPIOs n and n+16 share a channel.
    outputs = [("servo_" + s, servo_hz) for s in names] + [("motor_pwm", motor_hz)]
    seen = {}
    for name, hz in outputs:
        sl, ch = pwm_slice(gpio[name])
        for other, (osl, och, ohz) in seen.items():
            if osl == sl and och == ch:
                _bad("pins." + name, gpio[name], "drives PWM slice %d channel %s, the same output as pins.%s = %d"
                     % (sl, "AB"[ch], other, gpio[other]), "a GPIO on a free PWM channel")
            if osl == sl and ohz != hz:
                _bad("pins." + name, gpio[name], "shares PWM slice %d with pins.%s = %d at %g Hz, but needs %g Hz"
                     % (sl, other, gpio[other], ohz, hz),
                     "a GPIO on another slice (slice = (gpio >> 1) & 7)")
        seen[name] = (sl, ch, hz)

    pmin = _num(rng, "pulse_min_us", "servo_range.pulse_min_us", ABS_PULSE_MIN_US, ABS_PULSE_MAX_US)
    pmax = _num(rng, "pulse_max_us", "servo_range.pulse_max_us", ABS_PULSE_MIN_US, ABS_PULSE_MAX_US)
    lo, hi = (pmin, pmax) if pmin <= pmax else (pmax, pmin)
    if hi >= 1e6 / servo_hz:
        _bad("servo_range.pulse_max_us", hi, "longer than the PWM period %g us" % (1e6 / servo_hz), "below the period")
    # each servo: its safe pulse, and its pulse in every cycle state of a wrinkle on each tape of its set
    duty = {}
    for set_name in sets:
        for s in SET_SERVOS[set_name]:
            sv = _obj(servos, "servos." + s)
            d = {"safe": us_to_ns(_num(sv, "safe_us", "servos.%s.safe_us" % s, lo, hi))}
            for side in SET_TAPES[set_name]:
                tab = _obj(sv, "servos.%s.%s" % (s, side))
                d[side] = {}
                for st in CYCLE_STATES:
                    d[side][st] = us_to_ns(_num(tab, st + "_us", "servos.%s.%s.%s_us" % (s, side, st), lo, hi))
            duty[s] = d
    tapes = check_tapes(doc.get("tapes", DEFAULT_TAPES), sets)

    cyc = doc.get("wrinkle_cycle")
    if not isinstance(cyc, list) or len(cyc) != len(CYCLE_STATES):
        _bad("wrinkle_cycle", cyc, "must list the %d cycle steps" % len(CYCLE_STATES), ", ".join(CYCLE_STATES))
    mm_per_count = _num(roller, "mm_per_count", "roller.mm_per_count", 0.0, 10.0, lo_open=True)
    cycle = []
    for i, st in enumerate(CYCLE_STATES):
        step = cyc[i]
        f = "wrinkle_cycle[%d]" % i
        if not isinstance(step, dict) or step.get("state") != st:
            _bad(f + ".state", step.get("state") if isinstance(step, dict) else step, "steps run in a fixed order",
                 " -> ".join(CYCLE_STATES))
        if st == "advance":
            adv = _num(step, "advance_mm", f + ".advance_mm", 0.0, 1000.0, lo_open=True)
            cycle.append([st, 0, mm_to_counts(adv, mm_per_count)])
        else:
            cycle.append([st, int(_num(step, "duration_ms", f + ".duration_ms", 0.0, 60000.0)), 0])
    # each tape's advance (counts): its own advance_mm (a station upstream of the top one), else the cycle's
    tab = doc.get("tapes", DEFAULT_TAPES)
    advance = {}
    for name in tapes:
        e = tab[name]
        if "advance_mm" in e:
            advance[name] = mm_to_counts(_num(e, "advance_mm", "tapes.%s.advance_mm" % name, 0.0, 1000.0, lo_open=True),
                                         mm_per_count)
        else:
            advance[name] = cycle[-1][2]

    speed = _num(motion, "growth_speed_mm_per_s", "motion.growth_speed_mm_per_s", 0.0, 1000.0, lo_open=True)
    ff = _num(motion, "feedforward_duty_pct", "motion.feedforward_duty_pct", 0.0, 100.0)
    kp = _num(motion, "kp_pct_per_mm_per_s", "motion.kp_pct_per_mm_per_s", 0.0, 100.0)
    ki = _num(motion, "ki_pct_per_mm", "motion.ki_pct_per_mm", 0.0, 100.0)
    period = _int(motion, "control_period_ms", "motion.control_period_ms", 5, 200)
    angle = _num(turn, "planar_turn_angle_deg", "turn.planar_turn_angle_deg", 0.0, 180.0)
    spacing = _num(turn, "min_wrinkle_spacing_mm", "turn.min_wrinkle_spacing_mm", 0.0, 10000.0)
    max_step = _num(limits, "max_grow_step_mm", "limits.max_grow_step_mm", 0.0, 100000.0, lo_open=True)
    max_len = _num(limits, "max_program_length_mm", "limits.max_program_length_mm", 0.0, 1e6, lo_open=True)
    max_duty = _num(limits, "max_motor_duty_pct", "limits.max_motor_duty_pct", 0.0, 100.0, lo_open=True)
    stall = _int(limits, "stall_timeout_ms", "limits.stall_timeout_ms", 50, 60000)
    link = _int(limits, "link_timeout_ms", "limits.link_timeout_ms", 100, 60000)
    factor = _num(limits, "step_time_factor", "limits.step_time_factor", 1.0, 100.0)
    if ff > max_duty:
        _bad("motion.feedforward_duty_pct", ff, "above limits.max_motor_duty_pct = %g" % max_duty, "<= %g" % max_duty)
    return {
        "design_hash": design_hash,
        "gpio": gpio,
        "servo_freq_hz": servo_hz,
        "motor_freq_hz": motor_hz,
        "servo_duty_ns": duty,
        "tapes": tapes,
        "cycle": cycle,
        "advance_counts": advance,
        "mm_per_count": mm_per_count,
        "growth_speed_mm_per_s": speed,
        "feedforward_duty_pct": ff,
        "kp_pct_per_mm_per_s": kp,
        "ki_pct_per_mm": ki,
        "control_period_ms": period,
        "planar_turn_angle_deg": angle,
        "min_wrinkle_spacing_mm": spacing,
        "max_grow_step_mm": max_step,
        "max_program_length_mm": max_len,
        "max_motor_duty_pct": max_duty,
        "stall_timeout_ms": stall,
        "link_timeout_ms": link,
        "step_time_factor": factor,
    }


def check_tapes(tab, sets):
    """The ``tapes`` table -> ``{tape: (inducer servo, compensation servo)}``.

    Each entry names its inducer set (``top``/``bottom``, one the configuration has) and the
    compensation servo that presses during its wrinkle (a compensation servo of that set); a
    tape's name is one of its set's tapes (``left``/``right`` stay the top set's)."""
    if not isinstance(tab, dict) or not tab:
        _bad("tapes", tab, "must be an object naming at least one tape", "e.g. {\"left\": {\"set\": \"top\", "
             "\"compensation_servo\": \"compensation_right\"}}")
    out = {}
    for name in tab:
        e = tab[name]
        if not isinstance(name, str):
            _bad("tapes", name, "tape names are strings", "e.g. left")
        f = "tapes." + str(name)
        if not isinstance(e, dict):
            _bad(f, e, "must be an object", "{\"set\": ..., \"compensation_servo\": ...}")
        st = e.get("set")
        if st not in sets:
            _bad(f + ".set", st, "not an inducer set of this configuration", " or ".join("'%s'" % x for x in sets))
        if name not in SET_TAPES[st]:
            _bad(f, name, "not a tape of the %s set" % st, ", ".join(SET_TAPES[st]))
        comp = e.get("compensation_servo")
        arms = SET_SERVOS[st][1:]
        if comp not in arms:
            _bad(f + ".compensation_servo", comp, "not a compensation servo of the %s set" % st, " or ".join(arms))
        ind = e.get("inducer_servo", SET_SERVOS[st][0])
        if ind != SET_SERVOS[st][0]:
            _bad(f + ".inducer_servo", ind, "not the inducer servo of the %s set" % st, SET_SERVOS[st][0])
        arm = e.get("compensation_arm")
        if arm is not None and (arm not in arms or arm == comp):
            _bad(f + ".compensation_arm", arm, "not the %s set's other compensation arm" % st,
                 "the one of %s that is not compensation_servo" % " or ".join(arms))
        out[name] = (ind, comp)
    return out


def tape_of(st, f, applied):
    """The tape of a wrinkle step or command (``tape``, or ``side`` for the top tapes); ProtoError(18) otherwise."""
    tape, side = st.get("tape"), st.get("side")
    if tape is None:
        tape, key = side, "side"
    else:
        key = "tape"
        if side is not None and side != tape:
            _bad(f + ".side", side, "names another tape than %s.tape = %r" % (f, tape), "the same tape, or only one of them")
    if not isinstance(tape, str) or tape not in applied["tapes"]:
        _bad(f + "." + key, tape, "unknown %s: not a tape of the configuration" % key,
             "one of %s (controller.json tapes)" % ", ".join("'%s'" % t for t in applied["tapes"]))
    return tape


def advance_mm(applied, tape=None):
    """Feed length of the cycle's advance step after a wrinkle on ``tape`` (the cycle's when None), mm."""
    counts = applied["cycle"][-1][2] if tape is None else applied["advance_counts"][tape]
    return counts * applied["mm_per_count"]


def check_program(doc, applied):
    """Validate a parsed program.json against an applied configuration.

    Returns the steps as ``[("grow", counts) | ("wrinkle", tape), ...]``; a wrinkle step names its
    tape with ``tape`` or, for the top tapes, ``side`` (a tape of the configuration's ``tapes``). The feed
    between two wrinkles (the first one's advance plus the grow steps between them) must be
    at least the configuration's minimum wrinkle spacing. The feed before the program's first
    wrinkle depends on the tube as the program finds it: ``spacing_shortfall`` checks it when
    the program is run.
    """
    _schema(doc, PROGRAM_SCHEMA, PROGRAM_SCHEMA_VERSION, "program")
    if applied is None:
        raise ProtoError(21, "a program is checked against the active configuration; push one first")
    prov = doc.get("provenance")
    h = prov.get("design_hash") if isinstance(prov, dict) else None
    if h != applied["design_hash"]:
        _bad("provenance.design_hash", h, "program was planned for another design",
             "the active configuration's design hash %r" % applied["design_hash"])
    steps = doc.get("steps")
    if not isinstance(steps, list) or len(steps) > MAX_PROGRAM_STEPS:
        _bad("steps", type(steps).__name__, "must be a list of at most %d steps" % MAX_PROGRAM_STEPS, "a JSON list")
    out = []
    total = 0.0
    since = None  # feed since the last wrinkle, mm; None before the first
    last = None  # the last wrinkle's tape
    for i, st in enumerate(steps):
        f = "steps[%d]" % i
        op = st.get("op") if isinstance(st, dict) else None
        if op == "grow":
            mm = _num(st, "length_mm", f + ".length_mm", 0.0, applied["max_grow_step_mm"], lo_open=True)
            total += mm
            if since is not None:
                since += mm
            out.append(("grow", mm_to_counts(mm, applied["mm_per_count"])))
        elif op == "wrinkle":
            side = tape_of(st, f, applied)
            # within one encoder count, as the robot checks it: the advance is a whole number of counts
            spacing = spacing_after(applied, last)
            if since is not None and since < spacing - applied["mm_per_count"]:
                _bad(f, "%g mm since the previous wrinkle" % since, "closer than " + spacing_rule(applied, last),
                     "grow steps (plus the %g mm advance) adding up to at least %g mm between wrinkles" % (adv, spacing))
            last = side
            adv = advance_mm(applied, side)
            since = adv
            total += adv
            out.append(("wrinkle", side))
        else:
            _bad(f + ".op", op, "unknown step", "'grow' or 'wrinkle'")
    if total > applied["max_program_length_mm"]:
        _bad("steps", "%g mm in total" % total, "longer than limits.max_program_length_mm",
             "<= %g mm" % applied["max_program_length_mm"])
    return out


def spacing_after(applied, tape):
    """Least feed after a wrinkle on ``tape`` before the next one may be made (mm): the spacing,
    plus what the tape's own advance exceeds the cycle's (its station stands upstream, so its
    lifted span and fold need that much more to pass the nip). ``tape`` None or unknown: the spacing."""
    adv = applied["advance_counts"]
    extra = (adv[tape] - applied["cycle"][-1][2]) * applied["mm_per_count"] if tape in adv else 0.0
    return applied["min_wrinkle_spacing_mm"] + (extra if extra > 0 else 0.0)


def spacing_rule(applied, tape):
    """The spacing rule after a wrinkle on ``tape``, as messages name it."""
    need = spacing_after(applied, tape)
    base = applied["min_wrinkle_spacing_mm"]
    if need > base:
        return "turn.min_wrinkle_spacing_mm = %g + %g mm after a wrinkle on %s (its station stands upstream)" % (
            base, need - base, tape)
    return "turn.min_wrinkle_spacing_mm = %g" % base


def spacing_shortfall(steps, since_mm, applied, after_tape=None):
    """Whether a program started now keeps the wrinkle spacing at its first wrinkle.

    ``since_mm`` is the tube fed since the last wrinkle, whatever fed it (live grow, a program,
    a cycle's advance), or None when no wrinkle was made since boot. Returns None when the
    first wrinkle is far enough (or there is none, or ``since_mm`` is None), else
    ``(step_index, fed_mm, short_mm)``: the feed that will precede it and how much is missing.
    ``after_tape``: the tape of that last wrinkle (:func:`spacing_after`).
    """
    if since_mm is None:
        return None
    mpc = applied["mm_per_count"]
    spacing = spacing_after(applied, after_tape)
    fed = since_mm
    for i, st in enumerate(steps):
        if st[0] == "grow":
            fed += st[1] * mpc
        elif fed < spacing - mpc:  # within one count, as the runtime check
            return i, fed, spacing - fed
        else:
            return None
    return None


def _text(v):
    # status keeps 80 characters of a source path: its end, where the file's name is
    return (v if len(v) <= 80 else "..." + v[-77:]) if isinstance(v, str) else None


def _number(v):
    return v if not isinstance(v, bool) and isinstance(v, (int, float)) else None


def program_info(doc, steps, applied):
    """What the board tells about a program: its provenance (design hash, plan hash and file,
    the plan's length and turns, as written by ``vinedesign config``) and what it will feed by
    the board's own count (grow steps plus one advance per wrinkle, mm)."""
    prov = doc.get("provenance") if isinstance(doc, dict) else None
    prov = prov if isinstance(prov, dict) else {}
    wrinkles = 0
    counts = 0
    for op, arg in steps:
        if op == "grow":
            counts += arg
        else:
            wrinkles += 1
            counts += applied["advance_counts"][arg]
    return {"design_hash": _text(prov.get("design_hash")), "plan_hash": _text(prov.get("plan_hash")),
            "plan_source": _text(prov.get("plan_source")), "length_mm": _number(doc.get("length_mm")),
            "turns": _number(doc.get("turns")), "steps": len(steps), "wrinkles": wrinkles,
            "feed_mm": counts * applied["mm_per_count"]}
