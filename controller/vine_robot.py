"""The end device's outputs and the motion state machine (MicroPython, RP2040 or simulated).

Outputs: three hobby servos per inducer set (top; bottom too with four tapes) at the servo PWM
frequency (the inducer servo drives the support arms and, through the linkage gears, the bonding
arm; one compensation arm per tape), the
roller DC motor (PWM duty + direction pin) and its quadrature encoder (pin interrupts on both
edges of both channels). A *job* is a list of steps, ``("grow", counts)`` or
``("wrinkle", tape)``, from a program or from one live command; it is advanced by
``tick()`` without blocking, so frames keep being served while the robot moves.
"""

import time

import machine

import vine_config
from vine_proto import ProtoError

# Quadrature decoding: index (previous AB << 2 | new AB) -> count change.
_QDEC = (0, 1, -1, 0, -1, 0, 0, 1, 1, 0, 0, -1, 0, -1, 1, 0)
PROGRESS_MS = 250
APPROACH_S = 0.25
_NEVER = 1 << 29  # a stop count no move reaches (a small int on the Pico too)


class Robot:
    """Servo, motor and encoder outputs plus the job state machine."""

    def __init__(self, emit):
        self.emit = emit  # emit(dict): send an event to the host
        self.cfg = None
        self.servos = {}
        self.motor = None
        self.dir = None
        self.enc_pins = None
        self.count = 0  # encoder counts since boot
        self._ab = 0
        # The count at which the encoder interrupt itself cuts the motor (the running move's
        # target): the stop does not wait for the main loop, however late it runs.
        self.stop_at = _NEVER
        self.job = None
        # Encoder count at the last wrinkle (when its bond ended and its advance began); None
        # until the first wrinkle after boot. Feed since then is counted, whatever made it.
        self.wrinkle_count = None
        self.wrinkle_tape = None  # the tape of that wrinkle: a station upstream needs more feed after it
        self.last_fault = None
        self.duty_pct = 0.0

    # -- hardware ----------------------------------------------------------------------
    def configure(self, applied):
        """(Re)create every output from an applied configuration and go to the safe state."""
        self.release()
        g = applied["gpio"]
        self.cfg = applied
        hz = int(applied["servo_freq_hz"] + 0.5)
        for name, duty in applied["servo_duty_ns"].items():
            self.servos[name] = machine.PWM(machine.Pin(g["servo_" + name]), freq=hz, duty_ns=duty["safe"])
        self.dir = machine.Pin(g["motor_dir"], machine.Pin.OUT, value=0)
        self.motor = machine.PWM(machine.Pin(g["motor_pwm"]), freq=int(applied["motor_freq_hz"] + 0.5), duty_u16=0)
        a = machine.Pin(g["encoder_a"], machine.Pin.IN, machine.Pin.PULL_UP)
        b = machine.Pin(g["encoder_b"], machine.Pin.IN, machine.Pin.PULL_UP)
        self.enc_pins = (a, b)
        self._ab = (a.value() << 1) | b.value()
        trig = machine.Pin.IRQ_RISING | machine.Pin.IRQ_FALLING
        a.irq(self._edge, trig, hard=True)
        b.irq(self._edge, trig, hard=True)
        self.safe()

    def release(self):
        """Stop and free every output (before a new pin map is applied)."""
        self.safe()
        for p in self.servos.values():
            p.deinit()
        self.servos = {}
        if self.motor is not None:
            self.motor.deinit()
            self.motor = None
        if self.enc_pins is not None:
            for p in self.enc_pins:
                p.irq(None)
            self.enc_pins = None

    def _edge(self, _pin):
        a, b = self.enc_pins
        ab = (a.value() << 1) | b.value()
        self.count += _QDEC[(self._ab << 2) | ab]
        self._ab = ab
        m = self.motor
        if m is not None and self.count >= self.stop_at:
            m.duty_u16(0)  # no allocation: safe in a hard interrupt

    def set_motor(self, pct):
        """Roller motor forward at ``pct`` percent duty (0 stops it)."""
        self.duty_pct = pct
        if self.motor is not None:
            self.dir.value(1 if pct > 0 else 0)
            self.motor.duty_u16(int(pct * 655.35 + 0.5))

    def set_servos(self, tape, state, induce_ns=None):
        """Every servo to its pulse width for ``state`` of a wrinkle on ``tape``: the tape's inducer
        set's servo and its compensation servo (controller.json ``tapes``) through the tape's table,
        every other servo (the set's other arm, the other set) in its safe state. ``induce_ns``: a
        wrinkle at a chosen angle, the inducer's duty while it induces and bonds (the bonding arm
        follows it through the linkage)."""
        ind, comp = self.cfg["tapes"][tape]
        duty = self.cfg["servo_duty_ns"]
        for name, pwm in self.servos.items():
            d = duty[name]
            if name == ind and induce_ns is not None and state in ("induce", "bond"):
                pwm.duty_ns(induce_ns)
            else:
                pwm.duty_ns(d[tape][state] if name == ind or name == comp else d["safe"])

    def safe(self):
        """Safe state: motor off, every arm retracted."""
        self.stop_at = _NEVER
        self.set_motor(0.0)
        if self.cfg is not None:
            for name, pwm in self.servos.items():
                pwm.duty_ns(self.cfg["servo_duty_ns"][name]["safe"])

    def since_wrinkle_mm(self):
        """Tube fed since the last wrinkle (mm, from the encoder), or None before the first one."""
        if self.wrinkle_count is None or self.cfg is None:
            return None
        return (self.count - self.wrinkle_count) * self.cfg["mm_per_count"]

    # -- jobs --------------------------------------------------------------------------
    def busy(self):
        return self.job is not None

    def start(self, source, steps, crc=None):
        """Start a job: ``source`` is "program" or "live"; ``steps`` checked steps."""
        if self.cfg is None:
            raise ProtoError(21, "push a configuration first")
        if self.job is not None:
            raise ProtoError(10, "a %s job is running; stop it or wait" % self.job["source"])
        now = time.ticks_ms()
        self.job = {"source": source, "steps": steps, "i": -1, "crc": crc, "start": self.count,
                    "planned": 0, "wrinkles": 0, "t_progress": now, "phase": None}
        self._next(now)

    def progress(self):
        """The running job's progress, for status replies and events."""
        j = self.job
        if j is None:
            return None
        return {"source": j["source"], "step": j["i"], "steps": len(j["steps"]),
                "grown_mm": (self.count - j["start"]) * self.cfg["mm_per_count"], "wrinkles": j["wrinkles"]}

    def fault(self, code, msg):
        """Abort the job (if any) into the safe state and report it."""
        self.safe()
        p = self.progress()
        self.job = None
        self.last_fault = {"code": code, "msg": msg}
        ev = {"ev": "fault", "code": code, "msg": msg}
        if p is not None:
            ev.update(p)
        self.emit(ev)

    def _move(self, now, counts):
        # Targets are cumulative from the job's start so errors do not add up step by step.
        j = self.job
        j["planned"] += counts
        mm = counts * self.cfg["mm_per_count"]
        j["target"] = j["start"] + j["planned"]
        self.stop_at = j["target"]
        j["deadline"] = time.ticks_add(now, int(mm / self.cfg["growth_speed_mm_per_s"] * 1000.0 * self.cfg["step_time_factor"]) + 1000)
        j["t_ctl"] = now
        j["c_ctl"] = self.count
        j["t_moved"] = now
        j["c_moved"] = self.count
        j["integ"] = 0.0
        j["moving"] = True
        j["move_from"] = self.count
        self.set_motor(self.cfg["feedforward_duty_pct"])

    def _next(self, now):
        j = self.job
        j["i"] += 1
        if j["i"] >= len(j["steps"]):
            p = self.progress()
            self.safe()
            self.job = None
            p["ev"] = "done"
            self.emit(p)
            return
        step = j["steps"][j["i"]]
        op, arg = step[0], step[1]
        ev = {"ev": "step", "op": op, "arg": arg}
        if len(step) > 2:
            ev["inducer_ns"] = step[2]
        ev.update(self.progress())
        self.emit(ev)
        j["moving"] = False
        if op == "grow":
            j["phase"] = None
            self._move(now, arg)
        else:
            spacing = vine_config.spacing_after(self.cfg, self.wrinkle_tape)
            since = self.since_wrinkle_mm()
            # Within one encoder count: a grow of exactly the spacing may round half a count down.
            if since is not None and since < spacing - self.cfg["mm_per_count"]:
                self.fault(29, "%.1f mm fed since the last wrinkle, %s; grow at least %.1f mm more"
                           % (since, vine_config.spacing_rule(self.cfg, self.wrinkle_tape), spacing - since))
                return
            j["phase"] = -1
            self._phase(now)

    def _phase(self, now):
        j = self.job
        j["phase"] += 1
        if j["phase"] >= len(self.cfg["cycle"]):
            j["wrinkles"] += 1
            self._next(now)
            return
        state, ms, counts = self.cfg["cycle"][j["phase"]]
        if state == "advance":
            counts = self.cfg["advance_counts"][j["steps"][j["i"]][1]]  # the tape's own advance
        step = j["steps"][j["i"]]
        self.set_servos(step[1], state, step[2] if len(step) > 2 else None)
        if state == "advance":
            self.wrinkle_count = self.count  # the fold is bonded: the wrinkle is made here
            self.wrinkle_tape = j["steps"][j["i"]][1]
            self._move(now, counts)
        else:
            j["moving"] = False
            j["until"] = time.ticks_add(now, ms)

    def _control(self, now):
        """One speed-control update (PI on measured feed speed, mm/s) and motion checks."""
        j = self.job
        c = self.cfg
        if self.count >= j["target"]:
            self.set_motor(0.0)
            if j["phase"] is None:
                self._next(now)
            else:
                self._phase(now)
            return
        if self.count != j["c_moved"]:
            j["c_moved"] = self.count
            j["t_moved"] = now
        elif time.ticks_diff(now, j["t_moved"]) > c["stall_timeout_ms"]:
            self.fault(24, "no encoder count for %d ms at %.0f %% duty" % (c["stall_timeout_ms"], self.duty_pct))
            return
        if time.ticks_diff(now, j["deadline"]) > 0:
            self.fault(25, "step %d did not finish in time" % j["i"])
            return
        dt = time.ticks_diff(now, j["t_ctl"])
        if dt >= c["control_period_ms"]:
            speed = (self.count - j["c_ctl"]) * c["mm_per_count"] * 1000.0 / dt
            # Slow down over the last APPROACH_S of a move (to a tenth of the growth speed at
            # least), so the roller stops on its count instead of coasting past it.
            v = c["growth_speed_mm_per_s"]
            target = min(v, max(0.1 * v, (j["target"] - self.count) * c["mm_per_count"] / APPROACH_S))
            err = target - speed
            duty = c["feedforward_duty_pct"] * target / v + c["kp_pct_per_mm_per_s"] * err + c["ki_pct_per_mm"] * (j["integ"] + err * dt / 1000.0)
            if 0.0 < duty < c["max_motor_duty_pct"]:
                j["integ"] += err * dt / 1000.0  # integrate only when not saturated
            self.set_motor(min(max(duty, 0.0), c["max_motor_duty_pct"]))
            j["t_ctl"] = now
            j["c_ctl"] = self.count

    def tick(self):
        """Advance the running job; call often (every loop of the firmware)."""
        j = self.job
        if j is None:
            return
        now = time.ticks_ms()
        if j["moving"]:
            self._control(now)
        elif time.ticks_diff(now, j["until"]) >= 0:
            self._phase(now)
        j = self.job
        if j is not None and time.ticks_diff(now, j["t_progress"]) >= PROGRESS_MS:
            j["t_progress"] = now
            p = self.progress()
            p["ev"] = "progress"
            self.emit(p)
