// An emulated Raspberry Pi Pico running the real MicroPython image, for the vinedesign firmware.
//
// rp2040js (pinned in package.json) runs the RP2040; this harness supplies what a board has
// around the chip and rp2040js lacks:
//   * a W25Q16 SPI NOR flash behind the SSI (read, fast read, page program, sector/block
//     erase, write enable, status, JEDEC id, unique id), so littlefs writes persist; the
//     filesystem region (flash offset 0xA0000, 352 blocks of 4096 bytes, as MicroPython's
//     RPI_PICO board lays it out) is loaded from and saved to a host file;
//   * USB CDC bridged to one TCP client on 127.0.0.1 (like a serial port: one user at a time),
//     with real USB flow control: host bytes wait in the harness until the device arms its
//     OUT endpoint (rp2040js's own 512-byte FIFO drops what overflows it);
//   * the roller: the encoder pins turn in quadrature at --counts-per-s counts per second at
//     full motor PWM duty, in the sense of the direction pin, unless stalled;
//   * a trace (JSON lines, as controller/sim/machine.py writes): servo pulse widths in ns (both
//     inducer sets' six servos),
//     motor duty, direction level, encoder count, with the emulated time in ms since the
//     chip's last boot (a {"what":"boot"} row marks each boot);
//   * a power cut at the N-th flash write (page program or erase) from when it is armed:
//     that write is torn (half of it done), the chip stops and boots again from the flash as
//     it is; watchdog and machine.reset() reboot the same way (flash kept).
//
// Control: one JSON object per line on stdin, one JSON reply per line on stdout:
//   {"cmd":"stall","on":true}      {"cmd":"powercut","after_writes":N}   {"cmd":"reset"}
//   {"cmd":"info"}                 {"cmd":"save"}                       {"cmd":"quit"}
//   {"cmd":"record","path":F}      (log every flash write to F; no path: stop)
//   {"cmd":"load_fs","path":IMG}   (replace the filesystem region and boot from it)
// The first stdout line is {"ev":"listening","port":P}; others are replies or events
// ({"ev":"boot"}, {"ev":"powercut"}, {"ev":"reset"}).
//
// node harness.mjs --pico-dir DIR [--fs FILE] [--fs-init IMG] [--listen PORT]
//     [--trace FILE] [--counts-per-s N] [--wiring motor_pwm=6,...]

import fs from 'node:fs';
import net from 'node:net';
import path from 'node:path';
import readline from 'node:readline';
import { fileURLToPath } from 'node:url';
import { RP2040, USBCDC, ConsoleLogger, LogLevel } from 'rp2040js';

const FLASH_BYTES = 2 * 1024 * 1024; // W25Q16 on the Pico
const FS_OFFSET = 0xa0000; // MicroPython RPI_PICO: 2 MB - 1408 kB
const FS_BYTES = FLASH_BYTES - FS_OFFSET; // 352 blocks of 4096
const UF2_IMAGE = 'RPI_PICO-v1.28.0.uf2';
const JEDEC_ID = [0xef, 0x40, 0x15]; // Winbond W25Q16JV
const UNIQUE_ID = [0xe6, 0x61, 0x41, 0x04, 0x03, 0x5a, 0x5a, 0x5a];

function parseArgs(argv) {
  const here = path.dirname(fileURLToPath(import.meta.url));
  const a = {
    picoDir: process.env.VINE_PICO_DIR || path.resolve(here, '..', '..', '..', 'shared', 'pico'),
    fs: null, fsInit: null, listen: 0, trace: null, countsPerS: 13906,
    wiring: { servo_inducer: 2, servo_compensation_left: 4, servo_compensation_right: 5,
      servo_inducer_bottom: 3, servo_compensation_lower_left: 10, servo_compensation_lower_right: 11,
      motor_pwm: 6, motor_dir: 7, encoder_a: 8, encoder_b: 9 },
  };
  for (let i = 0; i < argv.length; i++) {
    const k = argv[i], v = argv[i + 1];
    if (k === '--pico-dir') { a.picoDir = v; i++; }
    else if (k === '--fs') { a.fs = v; i++; }
    else if (k === '--fs-init') { a.fsInit = v; i++; }
    else if (k === '--listen') { a.listen = Number(v); i++; }
    else if (k === '--trace') { a.trace = v; i++; }
    else if (k === '--counts-per-s') { a.countsPerS = Number(v); i++; }
    else if (k === '--wiring') {
      for (const item of v.split(',')) { const [n, g] = item.split('='); a.wiring[n.trim()] = Number(g); }
      i++;
    } else { throw new Error(`unknown argument ${k}`); }
  }
  return a;
}

const args = parseArgs(process.argv.slice(2));
const uf2Path = path.join(args.picoDir, UF2_IMAGE);
const bootromPath = path.join(args.picoDir, 'bootrom.bin');
for (const p of [uf2Path, bootromPath]) {
  if (!fs.existsSync(p)) {
    process.stderr.write(`missing ${p}: set VINE_PICO_DIR or --pico-dir to the folder with ${UF2_IMAGE} and bootrom.bin\n`);
    process.exit(3);
  }
}
const bootromBytes = fs.readFileSync(bootromPath);
const bootrom = new Uint32Array(bootromBytes.buffer, bootromBytes.byteOffset, bootromBytes.length / 4);

// -- the flash chip (persistent across reboots of the emulated chip) --------------------------
const flash = new Uint8Array(FLASH_BYTES).fill(0xff); // kept across boots
let live = flash; // the running chip's copy (rp2040js's flash array), written by the NOR model
{
  const uf2 = fs.readFileSync(uf2Path);
  for (let off = 0; off + 512 <= uf2.length; off += 512) {
    const magic0 = uf2.readUInt32LE(off), magic1 = uf2.readUInt32LE(off + 4);
    if (magic0 !== 0x0a324655 || magic1 !== 0x9e5d5157) continue;
    const target = uf2.readUInt32LE(off + 12), size = uf2.readUInt32LE(off + 16);
    flash.set(uf2.subarray(off + 32, off + 32 + size), target - 0x10000000);
  }
  const fsSource = args.fs && fs.existsSync(args.fs) ? args.fs : args.fsInit;
  if (fsSource) {
    const img = fs.readFileSync(fsSource);
    if (img.length !== FS_BYTES) {
      process.stderr.write(`${fsSource}: ${img.length} bytes, a filesystem image must be ${FS_BYTES} (352 x 4096)\n`);
      process.exit(3);
    }
    flash.set(img, FS_OFFSET);
  }
}

function saveFs() {
  if (args.fs) fs.writeFileSync(args.fs, live.subarray(FS_OFFSET, FLASH_BYTES));
}

const stats = { programs: 0, erases: 0, writes: 0, boots: 0 };
let cutAfter = null; // writes left before a power cut, or null
let stalled = false;

class NorFlash {
  // One SPI transaction at a time, framed by the chip select the ROM / SDK force through
  // IO_QSPI (GPIO_QSPI_SS_CTRL.OUTOVER). Each byte in gives one byte out.
  constructor(onWrite) { this.onWrite = onWrite; this.wel = false; this.selected = false; this.reset(); }
  reset() { this.cmd = null; this.n = 0; this.addr = 0; this.page = null; }
  select(on) {
    if (on && !this.selected) this.reset();
    if (!on && this.selected) this.finish();
    this.selected = on;
  }
  transfer(b) {
    if (!this.selected) return 0;
    const n = this.n++;
    if (n === 0) { this.cmd = b; if (b === 0x06) this.wel = true; if (b === 0x04) this.wel = false; return 0xff; }
    switch (this.cmd) {
      case 0x03: case 0x0b: { // read, fast read (one dummy byte)
        if (n <= 3) { this.addr = (this.addr << 8) | b; return 0xff; }
        if (this.cmd === 0x0b && n === 4) return 0xff;
        const v = live[this.addr & (FLASH_BYTES - 1)];
        this.addr++;
        return v;
      }
      case 0x02: // page program: bytes wrap inside the 256-byte page, applied at chip deselect
        if (n <= 3) { this.addr = (this.addr << 8) | b; return 0xff; }
        if (!this.page) this.page = [];
        this.page.push(b);
        return 0xff;
      case 0x20: case 0x52: case 0xd8:
        if (n <= 3) this.addr = (this.addr << 8) | b;
        return 0xff;
      case 0x05: return this.wel ? 0x02 : 0x00; // never busy: operations complete at deselect
      case 0x35: return 0x02; // QE set, so boot2 does not rewrite the status register
      case 0x9f: return JEDEC_ID[(n - 1) % 3];
      case 0x4b: return n <= 4 ? 0xff : UNIQUE_ID[(n - 5) % 8];
      default: return 0xff;
    }
  }
  finish() {
    const a = this.addr & (FLASH_BYTES - 1);
    if (this.cmd === 0x02 && this.n > 4 && this.wel) {
      const data = this.page || [];
      const keep = this.onWrite('program', a, data.length, data);
      const base = a & ~0xff;
      for (let i = 0; i < keep; i++) {
        const p = base + ((a + i) & 0xff);
        live[p] &= data[i]; // NOR programming only clears bits
      }
      this.wel = false;
    } else if ((this.cmd === 0x20 || this.cmd === 0x52 || this.cmd === 0xd8) && this.n >= 4 && this.wel) {
      const size = this.cmd === 0x20 ? 4096 : this.cmd === 0x52 ? 32768 : 65536;
      const base = a & ~(size - 1);
      const keep = this.onWrite('erase', base, size);
      live.fill(0xff, base, base + keep);
      this.wel = false;
    } else if (this.cmd === 0x01) {
      this.wel = false;
    }
    this.reset();
  }
}

// -- one boot of the chip --------------------------------------------------------------------
let sim = null; // the running chip's executor (see Runner)
let mcu = null;
let cdc = null;
let client = null;
let toDevice = []; // host bytes not yet taken by the device
let pendingRead = null; // [endpoint, size] of an armed OUT endpoint waiting for host bytes
let traceFile = args.trace ? fs.openSync(args.trace, 'a') : null;
let last = {};
let encoder = { count: 0, phase: 0, frac: 0 };
let rebootPending = null;

function out(obj) { process.stdout.write(JSON.stringify(obj) + '\n'); }

function nowMs() { return mcu ? mcu.clock.nanos / 1e6 : 0; }

function trace(pin, what, v) {
  if (traceFile !== null) {
    fs.writeSync(traceFile, JSON.stringify({ t_ms: Math.round(nowMs() * 1000) / 1000, pin, what, v }) + '\n');
  }
}

let writeLog = null; // file descriptor recording every write, or null

function onFlashWrite(kind, addr, size, data) {
  stats.writes++;
  if (writeLog !== null) {
    const hex = data ? Buffer.from(data).toString('hex') : '';
    fs.writeSync(writeLog, JSON.stringify({ n: stats.writes, kind, addr, size, data: hex }) + '\n');
  }
  if (kind === 'program') stats.programs++; else stats.erases++;
  if (cutAfter !== null) {
    cutAfter--;
    if (cutAfter <= 0) {
      cutAfter = null;
      // Power lost during this write: half of it reached the cells.
      scheduleReboot('powercut', { write: stats.writes, kind, addr });
      return Math.floor(size / 2);
    }
  }
  return size;
}

const nor = new NorFlash(onFlashWrite);

function installFlash(m) {
  const ssi = m.peripherals[0x18000];
  const rx = [];
  const origRead = ssi.readUint32.bind(ssi), origWrite = ssi.writeUint32.bind(ssi);
  ssi.readUint32 = (offset) => {
    switch (offset) {
      case 0x60: return rx.length ? rx.shift() : 0; // DR0
      case 0x24: return rx.length; // RXFLR
      case 0x20: return 0; // TXFLR: every byte is sent at once
      case 0x28: return 0x06 | (rx.length ? 0x08 : 0); // SR: TFE, TFNF, RFNE; never busy
      default: return origRead(offset);
    }
  };
  ssi.writeUint32 = (offset, value) => {
    if (offset === 0x60) { rx.push(nor.selected ? nor.transfer(value & 0xff) : 0); if (rx.length > 64) rx.shift(); return; }
    if (offset === 0x08) rx.length = 0; // SSIENR: enabling or disabling the SSI empties its FIFOs
    origWrite(offset, value);
  };
  // IO_QSPI: the chip select override. OUTOVER 2 = drive low (selected), 3 = high.
  const regs = new Uint32Array(0x40);
  const ioqspi = {
    readUint32(offset) { return regs[(offset & 0xfff) >> 2]; },
    writeUint32Atomic(offset, value, atomicType) {
      const i = (offset & 0xfff) >> 2;
      const cur = regs[i];
      regs[i] = atomicType === 1 ? cur ^ value : atomicType === 2 ? cur | value : atomicType === 3 ? cur & ~value : value;
      if (i === 3) { // GPIO_QSPI_SS_CTRL
        const over = (regs[i] >> 8) & 3;
        nor.select(over === 2);
      }
    },
  };
  m.peripherals[0x40018] = ioqspi;
}

function pwmOf(gpio) {
  const ch = mcu.pwm.channels[(gpio >> 1) & 7];
  const b = gpio & 1;
  const cc = b ? ch.cc >>> 16 : ch.cc & 0xffff;
  const top = ch.top;
  const div = ((ch.div >> 4) & 0xff || 256) + (ch.div & 0xf) / 16;
  const on = (ch.csr & 1) && mcu.gpio[gpio].functionSelect === 4;
  const highNs = on ? Math.round(Math.min(cc, top + 1) * div / mcu.clkSys * 1e9) : 0;
  const duty = on ? Math.min(cc, top + 1) / (top + 1) : 0;
  return { highNs, duty };
}

// The top inducer set, then the bottom one (four tapes; its pins carry no PWM on a two-tape board).
const SERVOS = ['servo_inducer', 'servo_compensation_left', 'servo_compensation_right',
  'servo_inducer_bottom', 'servo_compensation_lower_left', 'servo_compensation_lower_right'];

function sample() {
  // Every emulated millisecond: record output changes, and turn the roller.
  const w = args.wiring;
  for (const s of SERVOS) {
    const { highNs } = pwmOf(w[s]);
    if (last[s] !== highNs) { last[s] = highNs; trace(w[s], 'duty_ns', highNs); }
  }
  const motor = pwmOf(w.motor_pwm).duty;
  const dirPin = mcu.gpio[w.motor_dir];
  const dir = dirPin.outputEnable && dirPin.outputValue ? 1 : 0;
  const u16 = Math.round(motor * 65535);
  if (last.motor !== u16) { last.motor = u16; trace(w.motor_pwm, 'duty_u16', u16); }
  if (last.dir !== dir) { last.dir = dir; trace(w.motor_dir, 'level', dir); }
  return stalled ? 0 : motor * args.countsPerS * (dir ? 1 : -1);
}

function startRoller(m) {
  // The encoder: edges spread evenly in time at the rate the duty gives.
  const alarm = m.clock.createAlarm(() => {
    const rate = sample();
    encoder.frac += rate / 1000;
    const steps = Math.trunc(encoder.frac);
    encoder.frac -= steps;
    const n = Math.abs(steps);
    for (let k = 0; k < n; k++) {
      const edge = m.clock.createAlarm(() => stepEncoder(steps > 0 ? 1 : -1));
      edge.schedule(Math.floor((k + 0.5) * 1e6 / n));
    }
    alarm.schedule(1e6);
  });
  alarm.schedule(1e6);
  setEncoderPins(m, true);
}

function setEncoderPins(m, force) {
  // Only a pin whose level changes gets an edge (rp2040js flags an edge on every setInputValue).
  const ab = [0, 1, 3, 2][encoder.phase];
  const a = m.gpio[args.wiring.encoder_a], b = m.gpio[args.wiring.encoder_b];
  if (force || a.rawInputValue !== !!(ab >> 1)) a.setInputValue(!!(ab >> 1));
  if (force || b.rawInputValue !== !!(ab & 1)) b.setInputValue(!!(ab & 1));
}

function stepEncoder(d) {
  encoder.count += d;
  encoder.phase = (encoder.phase + d) & 3; // Gray code: A leads B going forward
  setEncoderPins(mcu);
  trace(args.wiring.encoder_a, 'count', encoder.count);
}

class Runner {
  // Executes the chip like rp2040js's Simulator (a sleeping core jumps to its next alarm), but
  // never lets emulated time run ahead of wall time: a real board does not, host and device
  // timeouts then keep their meaning, and an idle board leaves the CPU to the busy one.
  constructor(m) { this.m = m; this.stopped = true; this.timer = null; }
  execute() {
    this.stopped = false;
    this.wall0 = performance.now();
    this.emu0 = this.m.clock.nanos;
    this.slice();
  }
  slice() {
    this.timer = null;
    if (this.stopped) return;
    const { core, clock } = this.m;
    const ahead = (clock.nanos - this.emu0) / 1e6 - (performance.now() - this.wall0);
    if (ahead > 1) { this.timer = setTimeout(() => this.slice(), Math.min(ahead, 50)); return; }
    const cycleNanos = 8; // 125 MHz
    for (let i = 0; i < 200000 && !this.stopped; i++) {
      if (core.waiting) {
        const n = clock.nanosToNextAlarm;
        clock.tick(n);
        i += n / cycleNanos;
      } else {
        clock.tick(core.executeInstruction() * cycleNanos);
      }
    }
    if (!this.stopped) this.timer = setImmediate(() => this.slice());
  }
  stop() {
    this.stopped = true;
    if (this.timer !== null) { clearTimeout(this.timer); clearImmediate(this.timer); this.timer = null; }
  }
}

function boot() {
  stats.boots++;
  mcu = new RP2040();
  sim = new Runner(mcu);
  mcu.logger = new ConsoleLogger(LogLevel.Error);
  mcu.loadBootrom(bootrom); // resets the chip, which blanks rp2040js's flash array
  mcu.flash.set(flash); // the chip's XIP window reads the same bytes the NOR model writes
  live = mcu.flash;
  installFlash(mcu);
  last = {};
  mcu.watchdog = mcu.peripherals[0x40058];
  mcu.watchdog.onWatchdogTrigger = () => scheduleReboot('reset', { reason: mcu.watchdog.reason });
  cdc = new USBCDC(mcu.usbCtrl);
  const usb = mcu.usbCtrl;
  usb.onEndpointRead = (endpoint, size) => {
    if (endpoint !== cdc.outEndpoint) return;
    pendingRead = [endpoint, size];
    feedDevice();
  };
  cdc.onSerialData = (data) => {
    if (client) client.write(Buffer.from(data));
  };
  startRoller(mcu);
  trace(-1, 'boot', stats.boots); // t_ms counts from each boot of the chip
  mcu.core.PC = 0x10000000;
  sim.execute();
  out({ ev: 'boot', boots: stats.boots });
}


function feedDevice() {
  if (!pendingRead || toDevice.length === 0) return;
  const [ep, size] = pendingRead;
  pendingRead = null;
  const n = Math.min(size, toDevice.length);
  const buf = Uint8Array.from(toDevice.splice(0, n));
  mcu.usbCtrl.endpointReadDone(ep, buf);
}

function scheduleReboot(why, extra, beforeBoot) {
  if (rebootPending) return;
  rebootPending = why;
  sim.stop();
  setImmediate(() => {
    sim.stop();
    rebootPending = null;
    if (beforeBoot) beforeBoot();
    copyBack();
    saveFs();
    pendingRead = null;
    toDevice = [];
    if (client) { client.destroy(); client = null; } // the USB device left the bus
    out(Object.assign({ ev: why }, extra || {}));
    boot();
  });
}

function copyBack() {
  if (live !== flash) flash.set(live.subarray(0, FLASH_BYTES));
}

// -- TCP bridge ------------------------------------------------------------------------------
const server = net.createServer((sock) => {
  // One user of the port at a time: a new connection takes the port over (the previous one
  // may be a host that has closed but whose close is not seen yet).
  if (client) client.destroy();
  client = sock;
  toDevice = [];
  sock.setNoDelay(true);
  sock.on('data', (d) => { for (const b of d) toDevice.push(b); feedDevice(); });
  const drop = () => { if (client === sock) { client = null; toDevice = []; } };
  sock.on('close', drop);
  sock.on('error', drop);
});
server.listen(args.listen, '127.0.0.1', () => {
  out({ ev: 'listening', port: server.address().port });
  boot();
});

// -- control ---------------------------------------------------------------------------------
readline.createInterface({ input: process.stdin }).on('line', (line) => {
  let c;
  try { c = JSON.parse(line); } catch { out({ error: `not JSON: ${line}` }); return; }
  switch (c.cmd) {
    case 'stall': stalled = !!c.on; out({ ok: 'stall', on: stalled }); break;
    case 'powercut': cutAfter = c.after_writes; out({ ok: 'powercut', after_writes: cutAfter }); break;
    case 'reset': scheduleReboot('reset', { reason: 'host' }); out({ ok: 'reset' }); break;
    case 'save': copyBack(); saveFs(); out({ ok: 'save' }); break;
    case 'record': // log every flash write (kind, address, bytes) to a file, or stop logging
      if (writeLog !== null) { fs.closeSync(writeLog); writeLog = null; }
      if (c.path) writeLog = fs.openSync(c.path, 'w');
      out({ ok: 'record', path: c.path || null });
      break;
    case 'load_fs': { // replace the filesystem region with an image file and boot from it
      const img = fs.readFileSync(c.path);
      if (img.length !== FS_BYTES) { out({ error: `image of ${img.length} bytes, expected ${FS_BYTES}` }); break; }
      out({ ok: 'load_fs' });
      scheduleReboot('reset', { reason: 'load_fs' }, () => live.set(img, FS_OFFSET));
      break;
    }
    case 'info':
      out({ ok: 'info', t_ms: nowMs(), count: encoder.count, stalled, cut_after: cutAfter,
        programs: stats.programs, erases: stats.erases, writes: stats.writes, boots: stats.boots });
      break;
    case 'quit': copyBack(); saveFs(); out({ ok: 'quit' }); process.exit(0); break;
    default: out({ error: `unknown command ${c.cmd}` });
  }
});
process.stdin.on('end', () => { copyBack(); saveFs(); process.exit(0); });
