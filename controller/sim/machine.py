"""A simulated RP2040 board: the fake ``machine`` module the firmware imports under the
MicroPython unix port (this directory comes first on ``sys.path``).

It records every output change as a JSON line in the file named by ``VINE_SIM_TRACE``
(``{"t_ms", "pin", "what", "v"}``; a ``"loop"`` row ends each firmware loop that changed
something, so outputs between two such rows changed together), models PWM slices (both channels of a slice share one
frequency, as on the RP2040) and simulates the roller: the motor turns at
``VINE_SIM_COUNTS_PER_S`` encoder counts per second at full duty (default 6000), in the
sense set by the direction pin, and ``idle()`` turns that motion into quadrature edges on
the encoder pins, calling their interrupt handlers like the real pins would.

The simulated board's wiring is ``VINE_SIM_WIRING`` ("motor_pwm=6,motor_dir=7,encoder_a=8,
encoder_b=9", the default); a configuration with other pins drives nothing and stalls.
"""

import json
import os
import sys
import time

_T0 = time.ticks_ms()


def _env_int(name, default):
    v = os.getenv(name)
    return int(v) if v else default


class _Trace:
    def __init__(self):
        path = os.getenv("VINE_SIM_TRACE")
        self.f = open(path, "a") if path else None
        self.dirty = False

    def loop_end(self):
        # Outputs set within one firmware loop are simultaneous; mark where a loop ended.
        if self.dirty:
            self.dirty = False
            self.log(-1, "loop", 0)
            self.dirty = False

    def log(self, pin, what, v):
        if self.f is not None:
            self.dirty = True
            self.f.write(json.dumps({"t_ms": time.ticks_diff(time.ticks_ms(), _T0), "pin": pin, "what": what, "v": v}))
            self.f.write("\n")
            self.f.flush()


_trace = _Trace()


def _wiring():
    w = {"motor_pwm": 6, "motor_dir": 7, "encoder_a": 8, "encoder_b": 9}
    spec = os.getenv("VINE_SIM_WIRING")
    if spec:
        for item in spec.split(","):
            k, v = item.split("=")
            w[k.strip()] = int(v)
    return w


WIRING = _wiring()
COUNTS_PER_S = _env_int("VINE_SIM_COUNTS_PER_S", 6000)
_pins = {}  # gpio -> Pin
_pwms = {}  # gpio -> PWM
_slice_freq = {}  # slice -> Hz


class Pin:
    """A GPIO. Inputs driven by the simulation read the simulated level."""

    IN = 0
    OUT = 1
    PULL_UP = 1
    PULL_DOWN = 2
    IRQ_FALLING = 4
    IRQ_RISING = 8

    def __init__(self, id, mode=-1, pull=-1, value=None):
        if not isinstance(id, int) or not 0 <= id <= 29:
            raise ValueError("invalid pin")
        self.id = id
        self._handler = None
        self._trigger = 0
        old = _pins.get(id)
        self._v = old._v if old is not None else 0
        _pins[id] = self
        if mode != -1:
            self.mode = mode
        if value is not None:
            self.value(value)

    def value(self, v=None):
        if v is None:
            return self._v
        v = 1 if v else 0
        if v != self._v:
            self._v = v
            _trace.log(self.id, "level", v)

    def irq(self, handler=None, trigger=IRQ_FALLING | IRQ_RISING, hard=False):
        self._handler = handler
        self._trigger = trigger if handler else 0

    def _drive(self, v):
        # The simulation sets an input level and fires the pin interrupt on a matching edge.
        if v == self._v:
            return
        self._v = v
        if self._handler is not None and self._trigger & (self.IRQ_RISING if v else self.IRQ_FALLING):
            self._handler(self)


class PWM:
    """One PWM output; its frequency is that of its slice ((gpio >> 1) & 7)."""

    def __init__(self, dest, freq=None, duty_u16=None, duty_ns=None, invert=False):
        self.gpio = dest.id
        self.slice = (self.gpio >> 1) & 7
        self._ns = None
        self._u16 = 0
        _pwms[self.gpio] = self
        if freq is not None:
            self.freq(freq)
        if duty_ns is not None:
            self.duty_ns(duty_ns)
        if duty_u16 is not None:
            self.duty_u16(duty_u16)

    def freq(self, f=None):
        if f is None:
            return _slice_freq.get(self.slice, 0)
        if not 8 <= f <= 62500000:
            raise ValueError("freq out of range")
        _slice_freq[self.slice] = f
        # Both channels of the slice now run at f: record it for every output on the slice.
        for g, p in _pwms.items():
            if p.slice == self.slice:
                _trace.log(g, "freq", f)

    def duty_ns(self, ns=None):
        f = _slice_freq.get(self.slice, 0)
        if ns is None:
            return self._ns if self._ns is not None else (int(self._u16 * 1e9 / f / 65535) if f else 0)
        self._ns = ns
        self._u16 = int(ns * f * 65535 // 1000000000) if f else 0
        _trace.log(self.gpio, "duty_ns", ns)

    def duty_u16(self, d=None):
        if d is None:
            return self._u16
        self._u16 = d
        self._ns = None
        _trace.log(self.gpio, "duty_u16", d)

    def deinit(self):
        _pwms.pop(self.gpio, None)
        _trace.log(self.gpio, "deinit", 0)


class WDT:
    """Watchdog: if not fed within ``timeout`` ms the simulated board resets (exit 75)."""

    def __init__(self, id=0, timeout=5000):
        self.timeout = timeout
        self.fed = time.ticks_ms()
        global _wdt
        _wdt = self

    def feed(self):
        self.fed = time.ticks_ms()


_wdt = None


class _Roller:
    """The roller motor and its encoder, integrated in time."""

    def __init__(self):
        self.t = time.ticks_us()
        self.frac = 0.0
        self.phase = 0
        self.count = 0  # true encoder position, counts
        self.logged = 0

    def step(self):
        now = time.ticks_us()
        dt = time.ticks_diff(now, self.t) / 1e6
        self.t = now
        pwm = _pwms.get(WIRING["motor_pwm"])
        dirp = _pins.get(WIRING["motor_dir"])
        if pwm is None or dt <= 0:
            return
        speed = pwm._u16 / 65535.0 * COUNTS_PER_S * (1 if (dirp is not None and dirp._v) else -1)
        # At most 20 ms of motion per loop: while a busy host machine does not schedule the
        # firmware, the simulated roller waits too instead of running on past its target.
        self.frac += speed * min(dt, 0.02)
        a = _pins.get(WIRING["encoder_a"])
        b = _pins.get(WIRING["encoder_b"])
        n = 0
        while (self.frac >= 1.0 or self.frac <= -1.0) and n < 100000:
            d = 1 if self.frac > 0 else -1
            self.frac -= d
            self.count += d
            self.phase = (self.phase + d) & 3
            ab = (0, 1, 3, 2)[self.phase]  # Gray code: A leads B going forward
            if a is not None:
                a._drive(ab >> 1)
            if b is not None:
                b._drive(ab & 1)
            n += 1
            if pwm._u16 == 0:  # the firmware cut the motor in the edge's interrupt: no coasting
                self.frac = 0.0
                break
        if self.count != self.logged:
            self.logged = self.count
            _trace.log(WIRING["encoder_a"], "count", self.count)


_roller = _Roller()


def idle():
    """Advance the simulation (roller, encoder edges, watchdog) and wait about a millisecond."""
    _trace.loop_end()
    _roller.step()
    if _wdt is not None and time.ticks_diff(time.ticks_ms(), _wdt.fed) > _wdt.timeout:
        sys.stderr.write("simulated watchdog reset\n")
        sys.exit(75)
    time.sleep_us(500)


def unique_id():
    return b"\xe6\x61\x41\x04\x03\x5a\x5a\x5a"


def freq():
    return 125000000


def reset():
    sys.exit(75)
