"""``--target arduino``: a sketch for the Arduino adaptive-PD robot's kind of hardware.

Arduino UNO (ATmega328P, 16 MHz), an MPU-6050 on I2C, a quadrature encoder per wheel on the
external interrupts, one H-bridge per motor (PWM + direction pin), the motor battery on an
analog pin through a divider. The sketch runs the exported library at the scenario's rate
from Timer1, scales the raw readings with the scenario's sensor models (encoder counts per
revolution, the MPU-6050 full-scale ranges chosen from the scenario's sensor ranges), turns
the voltage command into a PWM duty with the nominal battery voltage (as the simulated PWM
driver does), cuts the motors beyond a tilt limit, streams telemetry in the robot log
format (:mod:`twipkit.identify.log`; the sidecar is written beside it) and takes gain and
reference updates over the serial port (kept in EEPROM with a CRC, refused outside the
design's bounds) and an identification excitation on command.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

from twipkit.errors import ConfigError
from twipkit.names import STATE_NAMES

__all__ = ["BAUD", "arduino_files", "build_sketch"]

BAUD = 250000
"""Serial rate: exact at 16 MHz (U2X, UBRR 7) and fast enough for a 200 Hz telemetry line."""
G0 = 9.80665      # m/s^2 per g of the MPU-6050 data sheet's scale
_ACCEL_FS = (2, 4, 8, 16)           # g
_GYRO_FS = (250, 500, 1000, 2000)   # deg/s
_DLPF = ((260, 0), (184, 1), (94, 2), (44, 3), (21, 4), (10, 5), (5, 6))   # Hz -> DLPF_CFG
_CORE = Path("/usr/share/arduino/hardware/arduino/avr")


def _choose(options: tuple[int, ...], needed: float | None, default: int) -> int:
    if needed is None:
        return default
    for fs in options:
        if fs >= needed * (1 - 1e-3):     # "2 g" written as 19.62 m/s^2
            return fs
    return options[-1]


def _hardware(laws: Any) -> dict[str, Any]:
    """The scaling constants of the sketch, from the scenario's sensor models."""
    spec = laws.scenario
    where = f"{spec.source}: --target arduino"
    if laws.model.input_unit != "V":
        raise ConfigError(f"{where}: the sketch drives DC motors through H-bridges (voltage "
                          f"commands); robot {laws.model.name!r} takes wheel torques "
                          f"({laws.model.input_unit!r}). Use --target c")
    if laws.estimator is None:
        raise ConfigError(f"{where}: the scenario has no estimator (ideal sensing: the "
                          "controller reads the true state), which the MPU-6050 + encoder "
                          "hardware cannot give; give it [estimator] kind = \"complementary\" "
                          "or use --target c")
    need = set(laws.estimator.required_measurements)
    have = {"accel_forward", "accel_up", "gyro_pitch", "gyro_yaw", "wheel_left", "wheel_right"}
    if need - have:
        raise ConfigError(f"{where}: the estimator reads {sorted(need - have)}, which the "
                          "sketch's hardware (MPU-6050 accelerometer and gyro, wheel encoders) "
                          "does not have; use --target c")
    sensors = laws.sensors
    acc = sensors.get("accelerometer")
    gyro = sensors.get("gyro")
    enc = sensors.get("encoders")
    if enc is None and {"wheel_left", "wheel_right"} & need:
        raise ConfigError(f"{where}: the estimator reads encoders but [sensors.encoders] "
                          "is missing")
    accel_fs = _choose(_ACCEL_FS, None if acc is None or acc.range is None
                       else acc.range / G0, 4)
    gyro_fs = _choose(_GYRO_FS, None if gyro is None or gyro.range is None
                      else math.degrees(gyro.range), 500)
    bw = None if gyro is None else gyro.bandwidth_hz
    dlpf = 0 if bw is None else min((c for f, c in _DLPF if f >= bw), default=6,
                                    key=lambda c: -c)
    actuator = spec.actuator or {}
    nominal = actuator.get("nominal_voltage")
    if nominal is None:
        motor = getattr(laws.model.params, "motor", None)
        nominal = None if motor is None else motor.voltage_limit
    return {
        "accel_fs_g": accel_fs, "accel_lsb": accel_fs * G0 / 32768.0,
        "gyro_fs_dps": gyro_fs, "gyro_lsb": math.radians(gyro_fs) / 32768.0,
        "dlpf": dlpf, "counts_per_rev": 0 if enc is None else enc.counts_per_rev,
        "mount_height": None if acc is None else acc.mount_height,
        "nominal_voltage": float(nominal),
        "tilt_cutoff": min(spec.fall_limit, math.radians(45.0)),
    }


def _sidecar(laws: Any, hw: dict[str, Any]) -> str:
    rate = 1.0 / laws.scenario.dt
    lines = [
        "# Sidecar of the telemetry the twip_firmware sketch streams (robot log format:",
        "# save the serial lines as run.csv and this file as run.toml, then `twip identify`).",
        "[log]", "version = 1", f"robot = {laws.model.name!r}",
        f"notes = \"twip_firmware export of scenario {laws.scenario.name}\"", "",
        "[commands]", "unit = \"voltage\"", "", "[columns]", "t = \"ms\"",
        "enc_left = \"counts\"", "enc_right = \"counts\"", "gyro_pitch = \"lsb\"",
        "gyro_yaw = \"lsb\"", "accel_forward = \"lsb\"", "accel_up = \"lsb\"",
        "battery = \"ignore\"", "mode = \"ignore\"", "",
        "[sensors.encoders]", f"counts_per_rev = {hw['counts_per_rev']}",
        f"rate_hz = {rate:g}", "",
        "[sensors.gyro]", f"lsb = {hw['gyro_lsb']!r}                 # rad/s per count "
        f"(+/-{hw['gyro_fs_dps']} deg/s)",
        f"full_scale = {math.radians(hw['gyro_fs_dps'])!r}", f"rate_hz = {rate:g}", "",
        "[sensors.accelerometer]",
        f"mount_height = {hw['mount_height'] if hw['mount_height'] is not None else 0.0!r}",
        f"lsb = {hw['accel_lsb']!r}                 # m/s^2 per count (+/-{hw['accel_fs_g']} g)",
        f"full_scale = {hw['accel_fs_g'] * G0!r}", f"rate_hz = {rate:g}", "",
    ]
    return "\n".join(lines)


def _readme(laws: Any, lib: Any, hw: dict[str, Any]) -> str:
    m = lib.manifest
    rate = 1.0 / m["dt"]
    height = "?" if hw["mount_height"] is None else f"{hw['mount_height']:g}"
    params = "\n".join(f"| `{p['name']}` | {p['value']:.6g} | {p['low']:.6g} .. {p['high']:.6g} "
                       f"| {p['unit']} |" for p in m["params"]) or "| (none) | | | |"
    return f"""# twip_firmware: {laws.scenario.name}

Generated by `twip export firmware {laws.scenario.source} --target arduino`.
Controller {m['controller']}, estimator {m['estimator']}, {rate:g} Hz, float.
Open `twip_firmware/twip_firmware.ino` in the Arduino IDE (board: Arduino UNO) and upload.
The folder holds its own copy of `twip_controller.c/.h`.

## Pin map (Arduino UNO)

| signal | pin | notes |
|---|---|---|
| MPU-6050 SDA / SCL | A4 / A5 | I2C at 400 kHz, address 0x68 (AD0 low), 3.3 V or 5 V module |
| left encoder A / B | D2 (INT0) / D4 | x2 decoding (both edges of A) |
| right encoder A / B | D3 (INT1) / D7 | x2 decoding |
| left H-bridge PWM / DIR | D5 / D8 | Timer0 PWM, 8 bits (976 Hz) |
| right H-bridge PWM / DIR | D6 / D9 | |
| motor battery | A0 | through a 20 kOhm / 10 kOhm divider (x3): 15 V full scale |

The loop runs from Timer1 (CTC, clock / 8) every {1e3 * m['dt']:g} ms. Serial: {BAUD} baud.

## Mounting and scaling

* MPU-6050 with its X axis forward, Y to the left, Z up along the body; then
  `accel_forward = ax`, `accel_up = az`, `gyro_pitch = gy`, `gyro_yaw = gz` (signs in
  `AXIS_*` at the top of the sketch). Mount it {height} m above the axle, as the
  scenario's accelerometer model says.
* Accelerometer +/-{hw['accel_fs_g']} g ({hw['accel_lsb']:.6g} m/s^2 per count), gyro
  +/-{hw['gyro_fs_dps']} deg/s ({hw['gyro_lsb']:.6g} rad/s per count), digital low-pass
  setting {hw['dlpf']}: chosen from the scenario's sensor ranges and gyro bandwidth.
* Encoders: {hw['counts_per_rev']} counts per wheel revolution (the scenario's
  `counts_per_rev`, counted as A-channel edges), wheel angle relative to the body.
* Motors: duty = command / {hw['nominal_voltage']:g} V (the nominal battery voltage), clipped
  to +/-1, 8-bit PWM.
* Tilt cut-off: the motors stop when the estimated tilt exceeds
  {math.degrees(hw['tilt_cutoff']):.0f} deg; send `arm` with the robot upright to restart.

## Calibration, in this order

1. **Axes.** Send `log on`, tilt the robot forward by hand: `accel_forward` must go
   negative and `gyro_pitch` positive while tilting; turn it left: `gyro_yaw` positive.
   Flip the `AXIS_*` signs if not.
2. **Encoders.** Roll the robot forward one wheel turn: both `enc_*` must rise by about
   {hw['counts_per_rev']}. Flip `ENC_LEFT_SIGN` / `ENC_RIGHT_SIGN` if a count falls.
3. **Motors.** Robot held off the ground, send `excite 2 1` (2 V for 1 s): both wheels must
   turn forward. Swap the motor leads (or `MOTOR_*_SIGN`) if one runs backward.
4. **Gyro bias.** Measured at every power-up over the first second: keep the robot still.
5. **Level.** Hold the robot upright at its balance point and send `cal`: the accelerometer
   offsets that make the tilt zero there are stored in EEPROM.
6. Release it and send `arm`.

## Serial commands (one per line)

* `log on` / `log off`: telemetry at the loop rate. A `#` line, the CSV header
  `t,u_left,u_right,enc_left,enc_right,gyro_pitch,gyro_yaw,accel_forward,accel_up,battery,mode`,
  then one line per tick (t in ms, u in V, raw sensor counts). Save the lines as `run.csv`
  with `telemetry.toml` renamed `run.toml`: that is a robot log for `twip identify`.
* `get`: the tunable parameters with their bounds; `set NAME VALUE`: change one (refused
  outside its bounds), saved in EEPROM with a CRC-16; `defaults`: back to the design.
* `ref NAME VALUE`: a reference state ({', '.join(STATE_NAMES)}; SI units), bounded by
  `REF_LIMIT`, saved in EEPROM.
* `excite VOLTS SECONDS`: the identification excitation: a pseudo-random binary sequence of
  +/-VOLTS added to both wheels' command (common mode) for SECONDS, at the loop rate, while the
  controller keeps balancing (at most 3 V, 20 s).
* `arm`: restart after a tilt cut-off.

## Tunable parameters

| name | design value | allowed | unit |
|---|---|---|---|
{params}
"""


_TEMPLATE = Path(__file__).with_name("templates") / "twip_firmware.ino.in"
"""The sketch, a str.format template (doubled braces are C's)."""

_FILL = {"accel_forward": "af", "accel_up": "au", "gyro_pitch": "gp", "gyro_yaw": "gy",
         "wheel_left": "wl", "wheel_right": "wr"}


def arduino_files(laws: Any, lib: Any) -> dict[str, str]:
    """The sketch folder, README and telemetry sidecar, by relative path.

    Raises
    ------
    ConfigError
        A torque-input robot, ideal sensing, or sensors the hardware lacks (an inclinometer).
    """
    if lib.manifest["precision"] != "float":
        raise ConfigError(f"{laws.scenario.source}: --target arduino needs --precision float "
                          "(an ATmega328P's double is 32 bits)")
    hw = _hardware(laws)
    rate = 1.0 / laws.scenario.dt
    fill = "\n".join(f"  readings[TWIP_R_{r['name'].upper()}] = {_FILL[r['name']]};"
                     for r in lib.manifest["readings"])
    sketch = _TEMPLATE.read_text().format(
        title=lib.manifest["title"], accel_lsb=repr(hw["accel_lsb"]), accel_fs=hw["accel_fs_g"],
        gyro_lsb=repr(hw["gyro_lsb"]), gyro_fs=hw["gyro_fs_dps"],
        accel_cfg=_ACCEL_FS.index(hw["accel_fs_g"]), gyro_cfg=_GYRO_FS.index(hw["gyro_fs_dps"]),
        dlpf=hw["dlpf"], rad_per_count=repr(2 * math.pi / max(hw["counts_per_rev"], 1)),
        cpr=hw["counts_per_rev"], nominal=repr(hw["nominal_voltage"]),
        cutoff=repr(hw["tilt_cutoff"]), ref_limit="1000.0f, 2.0f, 1000.0f, 3.0f, 0.2f, 1.0f",
        baud=BAUD, readings_fill=fill, name=laws.scenario.name, rate=f"{rate:g}")
    return {
        "twip_firmware/twip_firmware.ino": sketch,
        "twip_firmware/twip_controller.h": lib.header,
        "twip_firmware/twip_controller.c": lib.source,
        "README.md": _readme(laws, lib, hw),
        "telemetry.toml": _sidecar(laws, hw),
    }


def build_sketch(folder: Path, build: Path) -> dict[str, int]:
    """Compile and link ``folder``'s sketch against the Arduino AVR core (Debian's
    ``arduino-core-avr``) and its Wire and EEPROM libraries with avr-gcc -Os, as the Arduino
    IDE builds for an UNO; returns avr-size's flash and static RAM.

    Raises
    ------
    ConfigError
        The core or the AVR compilers are missing, or the sketch does not compile.
    """
    from twipkit.export.toolchain import avr_size, build_avr

    core = _CORE / "cores" / "arduino"
    if not core.is_dir():
        raise ConfigError(f"building the sketch needs the Arduino AVR core at {core} "
                          "(apt-get install arduino-core-avr)")
    build.mkdir(parents=True, exist_ok=True)
    sketch_dir = folder / "twip_firmware"
    ino = build / "twip_firmware.cpp"
    ino.write_text('#include <Arduino.h>\n' + (sketch_dir / "twip_firmware.ino").read_text())
    wire = _CORE / "libraries" / "Wire" / "src"
    eeprom = _CORE / "libraries" / "EEPROM" / "src"
    include = [core, _CORE / "variants" / "standard", wire, wire / "utility", eeprom,
               sketch_dir]
    defines = ["-DARDUINO=10807", "-DARDUINO_AVR_UNO", "-DARDUINO_ARCH_AVR",
               "-ffunction-sections", "-fdata-sections"]
    objects = []
    # WString.cpp needs a newer float.h than avr-gcc 5 has; the sketch uses no String
    sources = sorted(core.glob("*.c")) + sorted(p for p in core.glob("*.cpp")
                                                if p.name != "WString.cpp") + [
        wire / "Wire.cpp", wire / "utility" / "twi.c", ino, sketch_dir / "twip_controller.c"]
    for k, src in enumerate(sources):
        obj = build / f"{k:02d}_{src.stem}.o"
        cxx = src.suffix == ".cpp"
        extra = [*defines, "-c", "-Wno-error"]
        if cxx:
            extra += ["-fno-exceptions", "-fno-threadsafe-statics", "-std=gnu++11"]
        build_avr([src], obj, include=include, extra=extra, cxx=cxx, strict=src == ino or
                  src.name == "twip_controller.c")
        objects.append(obj)
    elf = build / "twip_firmware.elf"
    build_avr(objects, elf, extra=["-Wl,--gc-sections"], cxx=False, link_only=True)
    shutil.copy(elf, build / "firmware.elf")
    return avr_size(elf)
