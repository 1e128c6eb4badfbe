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
  `AXIS_*` at the top of the sketch). Mount it {hw['mount_height'] if hw['mount_height'] is not None else '?'} m above the
  axle, as the scenario's accelerometer model says.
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


_SKETCH = r"""// twip_firmware.ino -- generated by twipkit (`twip export firmware --target arduino`).
// {title}
// Hardware, pin map and calibration: README.md beside this folder.
#include <Arduino.h>
#include <Wire.h>
#include <EEPROM.h>
#include <util/crc16.h>
#include "twip_controller.h"

// ---- pins (README.md) ------------------------------------------------------------
static const uint8_t PIN_ENC_L_A = 2, PIN_ENC_L_B = 4, PIN_ENC_R_A = 3, PIN_ENC_R_B = 7;
static const uint8_t PIN_PWM_L = 5, PIN_DIR_L = 8, PIN_PWM_R = 6, PIN_DIR_R = 9;
static const uint8_t PIN_BATTERY = A0;
// ---- signs of the mounting (calibration steps 1-3) ---------------------------------
#define AXIS_FORWARD_SIGN 1      // accel_forward = +ax
#define AXIS_UP_SIGN 1           // accel_up = +az
#define AXIS_PITCH_SIGN 1        // gyro_pitch = +gy
#define AXIS_YAW_SIGN 1          // gyro_yaw = +gz
#define ENC_LEFT_SIGN 1
#define ENC_RIGHT_SIGN (-1)      // the right motor is mirrored
#define MOTOR_LEFT_SIGN 1
#define MOTOR_RIGHT_SIGN (-1)
// ---- scaling from the scenario's sensor models -------------------------------------
static const float ACCEL_LSB = {accel_lsb}f;   // m/s^2 per count (+/-{accel_fs} g)
static const float GYRO_LSB = {gyro_lsb}f;     // rad/s per count (+/-{gyro_fs} deg/s)
static const uint8_t MPU_ACCEL_CFG = {accel_cfg}, MPU_GYRO_CFG = {gyro_cfg}, MPU_DLPF = {dlpf};
static const float RAD_PER_COUNT = {rad_per_count}f;   // 2 pi / {cpr} counts per rev
static const float NOMINAL_VOLTAGE = {nominal}f;   // V: duty = command / this
static const float BATTERY_V_PER_ADC = 5.0f / 1023.0f * 3.0f;   // 20k / 10k divider
static const float TILT_CUTOFF = {cutoff}f;          // rad: motors off beyond this tilt
static const float REF_LIMIT[6] = {{{ref_limit}}};   // |reference| bounds, SI
static const uint8_t MPU_ADDR = 0x68;

static twip_state ctl;
static twip_real reference[6];
static volatile int32_t enc_left, enc_right;
static volatile uint8_t tick_due;
static float gyro_bias[2], accel_offset[2];
static uint8_t armed = 1, logging = 0;
static uint32_t ticks, excite_ticks;
static float excite_volts;
static uint16_t prbs = 0xACE1u;
static char line[40];
static uint8_t line_len;

// ---- EEPROM: magic, params, reference, accel offsets, CRC-16 -----------------------
struct Stored {{
  uint16_t magic;
  twip_real p[TWIP_N_PARAMS > 0 ? TWIP_N_PARAMS : 1];
  twip_real ref[6];
  float accel_offset[2];
  uint16_t crc;
}};
static const uint16_t MAGIC = 0x7A00u + TWIP_N_PARAMS;

static uint16_t crc_of(const Stored &s) {{
  const uint8_t *b = (const uint8_t *)&s;
  uint16_t crc = 0xFFFFu;
  for (size_t i = 0; i < offsetof(Stored, crc); ++i) crc = _crc16_update(crc, b[i]);
  return crc;
}}

static void save() {{
  Stored s;
  s.magic = MAGIC;
  for (uint8_t i = 0; i < TWIP_N_PARAMS; ++i) s.p[i] = ctl.p[i];
  for (uint8_t i = 0; i < 6; ++i) s.ref[i] = reference[i];
  s.accel_offset[0] = accel_offset[0]; s.accel_offset[1] = accel_offset[1];
  s.crc = crc_of(s);
  EEPROM.put(0, s);
}}

static void load() {{
  Stored s;
  EEPROM.get(0, s);
  if (s.magic != MAGIC || s.crc != crc_of(s)) return;        // blank or corrupt: defaults
  twip_state trial;
  twip_init(&trial);
  for (uint8_t i = 0; i < TWIP_N_PARAMS; ++i)
    if (!twip_set_param(&trial, i, s.p[i])) return;           // out of the design's bounds
  for (uint8_t i = 0; i < 6; ++i)
    if (!(fabs(s.ref[i]) <= REF_LIMIT[i])) return;
  for (uint8_t i = 0; i < TWIP_N_PARAMS; ++i) ctl.p[i] = trial.p[i];
  for (uint8_t i = 0; i < 6; ++i) reference[i] = s.ref[i];
  accel_offset[0] = s.accel_offset[0]; accel_offset[1] = s.accel_offset[1];
}}

// ---- sensors and motors --------------------------------------------------------------
static void mpu_write(uint8_t reg, uint8_t value) {{
  Wire.beginTransmission(MPU_ADDR); Wire.write(reg); Wire.write(value); Wire.endTransmission();
}}

static bool mpu_read(int16_t raw[7]) {{     // ax, ay, az, temperature, gx, gy, gz
  Wire.beginTransmission(MPU_ADDR); Wire.write(0x3B);
  if (Wire.endTransmission(false) != 0) return false;
  if (Wire.requestFrom(MPU_ADDR, (uint8_t)14) != 14) return false;
  for (uint8_t i = 0; i < 7; ++i) {{ int16_t hi = Wire.read(); raw[i] = (hi << 8) | Wire.read(); }}
  return true;
}}

static void isr_left() {{ enc_left += (digitalRead(PIN_ENC_L_A) == digitalRead(PIN_ENC_L_B)) ? -ENC_LEFT_SIGN : ENC_LEFT_SIGN; }}
static void isr_right() {{ enc_right += (digitalRead(PIN_ENC_R_A) == digitalRead(PIN_ENC_R_B)) ? -ENC_RIGHT_SIGN : ENC_RIGHT_SIGN; }}

ISR(TIMER1_COMPA_vect) {{ tick_due = 1; }}

static void motor(uint8_t pwm_pin, uint8_t dir_pin, int8_t sign, float volts) {{
  float duty = sign * volts / NOMINAL_VOLTAGE;             // as the simulated PWM driver
  if (duty > 1.0f) duty = 1.0f;
  if (duty < -1.0f) duty = -1.0f;
  digitalWrite(dir_pin, duty < 0 ? HIGH : LOW);
  analogWrite(pwm_pin, (int)(fabs(duty) * 255.0f + 0.5f));
}}

// ---- serial commands -----------------------------------------------------------------
static int8_t param_index(const char *name) {{
  static const char names[] PROGMEM = TWIP_PARAM_NAMES;
  int8_t index = 0;
  uint8_t k = 0;
  for (uint16_t i = 0;; ++i) {{
    char c = pgm_read_byte(&names[i]);
    if (c == ',' || c == 0) {{
      if (name[k] == 0 && k > 0) return index;
      if (c == 0) return -1;
      ++index; k = 0;
      continue;
    }}
    if (k != 0xFF && name[k] == c) ++k; else k = 0xFF;
  }}
}}

static void command(char *text) {{
  char *word = strtok(text, " "), *a = strtok(NULL, " "), *b = strtok(NULL, " ");
  if (!word) return;
  if (!strcmp(word, "log") && a) {{
    logging = !strcmp(a, "on");
    if (logging) Serial.println(F("t,u_left,u_right,enc_left,enc_right,gyro_pitch,gyro_yaw,accel_forward,accel_up,battery,mode"));
  }} else if (!strcmp(word, "get")) {{
    Serial.print(F("# params " TWIP_PARAM_NAMES ":"));
    for (uint8_t i = 0; i < TWIP_N_PARAMS; ++i) {{
      Serial.print(' '); Serial.print(ctl.p[i], 6); Serial.print('['); Serial.print(twip_param_low(i), 6);
      Serial.print(','); Serial.print(twip_param_high(i), 6); Serial.print(']');
    }}
    Serial.println();
  }} else if (!strcmp(word, "set") && a && b) {{
    int8_t i = param_index(a);
    if (i >= 0 && twip_set_param(&ctl, (uint8_t)i, (twip_real)atof(b))) {{ save(); Serial.println(F("# ok")); }}
    else Serial.println(F("# refused: unknown name or outside the design's bounds (get)"));
  }} else if (!strcmp(word, "ref") && a && b) {{
    static const char *const states[6] = {{"x", "v", "psi", "psi_dot", "phi", "phi_dot"}};
    float value = atof(b);
    for (uint8_t i = 0; i < 6; ++i)
      if (!strcmp(a, states[i])) {{
        if (fabs(value) <= REF_LIMIT[i]) {{ reference[i] = value; save(); Serial.println(F("# ok")); }}
        else Serial.println(F("# refused: outside REF_LIMIT"));
        return;
      }}
    Serial.println(F("# refused: unknown state"));
  }} else if (!strcmp(word, "excite") && a && b) {{
    float volts = atof(a), seconds = atof(b);
    if (volts > 0 && volts <= 3.0f && seconds > 0 && seconds <= 20.0f) {{
      excite_volts = volts; excite_ticks = (uint32_t)(seconds * TWIP_RATE_HZ); Serial.println(F("# ok"));
    }} else Serial.println(F("# refused: 0 < VOLTS <= 3, 0 < SECONDS <= 20"));
  }} else if (!strcmp(word, "cal")) {{
    float f = 0, u = 0;
    int16_t raw[7];
    for (uint8_t n = 0; n < 100; ++n) {{ if (mpu_read(raw)) {{ f += AXIS_FORWARD_SIGN * raw[0] * ACCEL_LSB; u += AXIS_UP_SIGN * raw[2] * ACCEL_LSB; }} delay(2); }}
    accel_offset[0] = f / 100; accel_offset[1] = u / 100 - 9.81f;   // upright: (0, +g)
    save(); Serial.println(F("# calibrated"));
  }} else if (!strcmp(word, "defaults")) {{
    twip_init(&ctl); for (uint8_t i = 0; i < 6; ++i) reference[i] = 0; save(); Serial.println(F("# defaults"));
  }} else if (!strcmp(word, "arm")) {{
    twip_init(&ctl); load(); armed = 1; Serial.println(F("# armed"));
  }} else Serial.println(F("# commands: log on|off, get, set NAME VALUE, ref NAME VALUE, excite VOLTS SECONDS, cal, defaults, arm"));
}}

// ---- setup and the fixed-rate loop ---------------------------------------------------
void setup() {{
  Serial.begin({baud});
  Wire.begin(); Wire.setClock(400000);
  mpu_write(0x6B, 0x00);                   // wake up
  mpu_write(0x1A, MPU_DLPF);
  mpu_write(0x1B, MPU_GYRO_CFG << 3);
  mpu_write(0x1C, MPU_ACCEL_CFG << 3);
  pinMode(PIN_ENC_L_A, INPUT_PULLUP); pinMode(PIN_ENC_L_B, INPUT_PULLUP);
  pinMode(PIN_ENC_R_A, INPUT_PULLUP); pinMode(PIN_ENC_R_B, INPUT_PULLUP);
  pinMode(PIN_DIR_L, OUTPUT); pinMode(PIN_DIR_R, OUTPUT);
  attachInterrupt(digitalPinToInterrupt(PIN_ENC_L_A), isr_left, CHANGE);
  attachInterrupt(digitalPinToInterrupt(PIN_ENC_R_A), isr_right, CHANGE);
  int16_t raw[7];                           // gyro bias: one second, robot still
  for (uint8_t n = 0; n < 100; ++n) {{
    if (mpu_read(raw)) {{ gyro_bias[0] += AXIS_PITCH_SIGN * raw[5] * GYRO_LSB; gyro_bias[1] += AXIS_YAW_SIGN * raw[6] * GYRO_LSB; }}
    delay(10);
  }}
  gyro_bias[0] /= 100; gyro_bias[1] /= 100;
  twip_init(&ctl);
  load();
  noInterrupts();                           // Timer1: CTC at the loop rate, clock / 8
  TCCR1A = 0; TCCR1B = _BV(WGM12) | _BV(CS11);
  OCR1A = (uint16_t)(F_CPU / 8 / TWIP_RATE_HZ - 1);
  TIMSK1 = _BV(OCIE1A);
  interrupts();
  Serial.println(F("# twip_firmware: {name} at {rate} Hz; send 'log on'"));
}}

void loop() {{
  while (Serial.available()) {{
    char c = Serial.read();
    if (c == '\n' || c == '\r') {{ line[line_len] = 0; if (line_len) command(line); line_len = 0; }}
    else if (line_len < sizeof(line) - 1) line[line_len++] = c;
  }}
  if (!tick_due) return;
  tick_due = 0;
  int16_t raw[7] = {{0, 0, 0, 0, 0, 0, 0}};
  mpu_read(raw);
  noInterrupts();
  const int32_t left = enc_left, right = enc_right;
  interrupts();
  const float af = AXIS_FORWARD_SIGN * raw[0] * ACCEL_LSB - accel_offset[0];
  const float au = AXIS_UP_SIGN * raw[2] * ACCEL_LSB - accel_offset[1];
  const float gp = AXIS_PITCH_SIGN * raw[5] * GYRO_LSB - gyro_bias[0];
  const float gy = AXIS_YAW_SIGN * raw[6] * GYRO_LSB - gyro_bias[1];
  const float wl = left * RAD_PER_COUNT, wr = right * RAD_PER_COUNT;
  twip_real readings[TWIP_N_READINGS];
{readings_fill}
  (void)af; (void)au; (void)gp; (void)gy; (void)wl; (void)wr;
  twip_real u[2];
  twip_step(&ctl, readings, reference, u);
  if (excite_ticks) {{                     // PRBS (16-bit Galois LFSR), common mode
    prbs = (prbs >> 1) ^ (-(prbs & 1u) & 0xB400u);
    const float e = (prbs & 1u) ? excite_volts : -excite_volts;
    u[0] += e; u[1] += e; --excite_ticks;
  }}
  for (uint8_t i = 0; i < 2; ++i) {{          // saturation at the battery's nominal voltage
    if (u[i] > NOMINAL_VOLTAGE) u[i] = NOMINAL_VOLTAGE;
    if (u[i] < -NOMINAL_VOLTAGE) u[i] = -NOMINAL_VOLTAGE;
  }}
  if (fabs(ctl.xhat[4]) > TILT_CUTOFF) armed = 0;    // fallen: motors off until 'arm'
  if (!armed) {{ u[0] = 0; u[1] = 0; }}
  motor(PIN_PWM_L, PIN_DIR_L, MOTOR_LEFT_SIGN, u[0]);
  motor(PIN_PWM_R, PIN_DIR_R, MOTOR_RIGHT_SIGN, u[1]);
  if (logging) {{
    Serial.print(ticks * (1000.0f / TWIP_RATE_HZ), 1); Serial.print(',');
    Serial.print(u[0], 3); Serial.print(','); Serial.print(u[1], 3); Serial.print(',');
    Serial.print(left); Serial.print(','); Serial.print(right); Serial.print(',');
    Serial.print(AXIS_PITCH_SIGN * raw[5]); Serial.print(','); Serial.print(AXIS_YAW_SIGN * raw[6]); Serial.print(',');
    Serial.print(AXIS_FORWARD_SIGN * raw[0]); Serial.print(','); Serial.print(AXIS_UP_SIGN * raw[2]); Serial.print(',');
    Serial.print(analogRead(PIN_BATTERY) * BATTERY_V_PER_ADC, 2); Serial.print(',');
    Serial.println(armed ? (excite_ticks ? 2 : 1) : 0);
  }}
  ++ticks;
}}
"""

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
    sketch = _SKETCH.format(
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
