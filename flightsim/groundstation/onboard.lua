--[[
cmpio on-board timing for one UAV (ArduPlane Lua scripting, Lua 5.3): the release at the gate at the
planned GPS time and the schedule keeping, the rules of flightsim/groundstation/release.py and
keeper.py line by line, so a lost telemetry link no longer costs the common arrival.

Written by `cmpio mission DIR --onboard` (flightsim/groundstation/onboard.py); everything fixed for
this UAV is in the constants block below. The common route start t0 is one setting, two parameters
(ArduPilot parameters are float32): CMT_WEEK (GPS week) and CMT_TOW (GPS seconds of that week, in
1/16 s steps). Install: copy this file to the SD card's APM/scripts/, SCR_ENABLE 1, reboot.
See docs/howto/onboard-timing.md.

Numbers: ArduPilot's Lua uses single-precision floats. Positions are kept in metres of the plan's
local frame (|x| < 100 km: 8 mm steps), times in seconds of route time (t = 0 at t0), GPS time is
taken apart into integer milliseconds before it is subtracted.
--]]

-- @CONSTANTS@

local TWO_PI = 2.0 * math.pi
-- The rules' numbers, from their one specification in Python (onboard.py `rule_constants`): release.py,
-- keeper.py and the ground station's glue around them (fleet.py)
local R = C.rules
local FREEZE_S = R.freeze_s
local SETTLE_S = R.settle_s
local CAPTURE_TOLERANCE = R.capture_tolerance
local ARC_STEP_RAD = R.arc_step_rad
local NEWTON_STEPS = R.newton_steps
local ESTABLISHED_BAND = R.established_band
local ESTABLISHED_COURSE_DEG = R.established_course_deg
local ESTABLISHED_S = R.established_s
local RELEASE_RESEND_S = R.release_resend_s
local SPEED_DEADBAND_MPS = R.speed_deadband_mps
local SPEED_REFRESH_S = R.speed_refresh_s

local MAV_CMD_DO_CHANGE_SPEED = 178
local MODE_AUTO = 10
local WEEK_MS = 604800000
local PERIOD_MS = 100
local SEV_WARNING, SEV_NOTICE, SEV_INFO = 4, 5, 6

local function hypot(a, b) return math.sqrt(a * a + b * b) end
local function clamp(v, lo, hi) return math.min(math.max(v, lo), hi) end

-- ----------------------------------------------------------------- release.py

local function along_hold_circle(h, x, y, vx, vy)
  local dx, dy = x - h.cx, y - h.cy
  local r = hypot(dx, dy)
  local speed = hypot(vx, vy)
  if r <= 0.0 or speed < 1.0 or math.abs(r - h.r) >= ESTABLISHED_BAND * h.r then return false end
  local tx, ty
  if h.dir > 0 then tx, ty = dy, -dx else tx, ty = -dy, dx end
  return (vx * tx + vy * ty) / (speed * r) >= math.cos(math.rad(ESTABLISHED_COURSE_DEG))
end

local function bearing_rad(cx, cy, x, y) return math.atan(x - cx, y - cy) % TWO_PI end

local Release = {}
Release.__index = Release

function Release.new(h, gate_time_s, nominal, lo, hi, every)
  local s = setmetatable({}, Release)
  s.h, s.gate_time_s, s.nominal, s.lo, s.hi, s.every = h, gate_time_s, nominal, lo, hi, every or 1.0
  s.gate_bearing = bearing_rad(h.cx, h.cy, h.gx, h.gy)
  s.released_at_s, s.release_error_s, s.laps_left = nil, nil, nil
  s.last_cmd_t, s.last_speed, s.last_rem, s.pass_armed = -math.huge, nil, nil, true
  s.radius_est = h.r
  s.windy = (h.wx ~= 0.0 or h.wy ~= 0.0)
  return s
end

function Release:remaining_arc_rad(x, y)
  return ((self.gate_bearing - bearing_rad(self.h.cx, self.h.cy, x, y)) * self.h.dir) % TWO_PI
end

-- returns (speed TAS m/s or nil, release)
function Release:update(t_s, x, y, gs)
  if self.released_at_s ~= nil then return nil, false end
  local h = self.h
  local rho = hypot(x - h.cx, y - h.cy)
  if math.abs(rho - h.r) > CAPTURE_TOLERANCE * h.r then
    self.last_rem = nil
    return nil, false
  end
  local rem = self:remaining_arc_rad(x, y)
  local left_s = self.gate_time_s - t_s
  gs = math.max(gs, 1.0)
  self.radius_est = self.radius_est + 0.02 * (rho - self.radius_est)
  rho = self.radius_est
  if self.laps_left == nil then
    self.laps_left = self:choose_laps(rem, rho, left_s)
  elseif self.last_rem ~= nil and self.last_rem < 0.5 * math.pi and rem > 1.5 * math.pi and self.pass_armed then
    self.laps_left = self.laps_left - 1
    self.pass_armed = false
  end
  -- required() for this update's lap count is computed once and reused below (Python computes it
  -- twice; in wind it walks the whole arc, the script's costliest step)
  local req, req_laps = nil, nil
  if rem < math.pi then
    self.pass_armed = true
  elseif left_s > FREEZE_S then
    req, req_laps = self:required(rem, rho, left_s, self.laps_left), self.laps_left
    if not (self.lo <= req and req <= self.hi) then self.laps_left = self:choose_laps(rem, rho, left_s) end
  end
  self.last_rem = rem
  local to_gate_m = rem * rho
  if self.laps_left <= 0 and to_gate_m <= gs * self.every then
    self.released_at_s = t_s
    self.release_error_s = t_s + to_gate_m / gs - self.gate_time_s
    return nil, true
  end
  if self.laps_left < 0 then self.laps_left = 0 end
  if left_s <= FREEZE_S then return nil, false end
  if t_s - self.last_cmd_t < self.every then return nil, false end  -- speed() would drop it
  if req_laps ~= self.laps_left then req = self:required(rem, rho, left_s, self.laps_left) end
  return self:speed(t_s, clamp(req, self.lo, self.hi)), false
end

function Release:required(rem, rho, left_s, laps)
  if self.windy then return self:required_in_wind(rem, rho, left_s, laps) end
  local arc_m = (rem + TWO_PI * laps) * rho
  if left_s > SETTLE_S + FREEZE_S then return (arc_m - self.nominal * SETTLE_S) / (left_s - SETTLE_S) end
  return arc_m / left_s
end

-- the arc's nodes go into these buffers, reused (no garbage: ArduPilot's scripting heap is small);
-- entries past the current n are stale and never read
local ALONG, CROSS, TO_GATE = {}, {}, {}

-- the arc still to fly in midpoint nodes, gate last: share (rad), wind along and across the track
function Release:arc(rem, laps)
  local total = rem + TWO_PI * laps
  local n = math.max(1, math.ceil(total / ARC_STEP_RAD))
  local share, along, cross = total / n, ALONG, CROSS
  local dir, wx, wy = self.h.dir, self.h.wx, self.h.wy
  for i = 1, n do
    local before = total * (1.0 - ((i - 1) + 0.5) / n)
    local track = self.gate_bearing - dir * before + dir * 0.5 * math.pi
    local ux, uy = math.sin(track), math.cos(track)
    along[i] = wx * ux + wy * uy
    cross[i] = wx * uy - wy * ux
  end
  return n, share, along, cross
end

-- Newton's method on t(V) = sum(share * rho / g(V)) over nodes first..last
function Release:solve_tas(first, last, share, along, cross, rho, time_s)
  local lo = hypot(self.h.wx, self.h.wy) + 1.0
  local hi = 3.0 * self.nominal
  if time_s <= 0 then return hi end
  local arc = rho * share * (last - first + 1)
  local v = clamp(arc / time_s, lo, hi)
  for _ = 1, NEWTON_STEPS do
    local t, dt_dv = 0.0, 0.0
    for i = first, last do
      local root = math.sqrt(math.max(v * v - cross[i] * cross[i], 1e-9))
      local g = math.max(root + along[i], 1e-9)
      t = t + share * rho / g
      dt_dv = dt_dv - share * rho * (v / root) / (g * g)
    end
    if dt_dv >= 0 then break end
    v = clamp(v - (t - time_s) / dt_dv, lo, hi)
  end
  return v
end

function Release:required_in_wind(rem, rho, left_s, laps)
  local n, share, along, cross = self:arc(rem, laps)
  if left_s > SETTLE_S + FREEZE_S then
    -- time from each node to the gate at the nominal TAS; the nodes flown before the final SETTLE_S
    local to_gate, acc = TO_GATE, 0.0
    for i = n, 1, -1 do
      local g = math.sqrt(math.max(self.nominal ^ 2 - cross[i] * cross[i], 1e-9)) + along[i]
      acc = acc + share * rho / math.max(g, 1e-9)
      to_gate[i] = acc
    end
    local last = 0
    for i = 1, n do
      if to_gate[i] > SETTLE_S then last = i else break end
    end
    if last == 0 then return self.nominal * (to_gate[1] - SETTLE_S) / (left_s - SETTLE_S) end
    return self:solve_tas(1, last, share, along, cross, rho, left_s - SETTLE_S)
  end
  return self:solve_tas(1, n, share, along, cross, rho, left_s)
end

-- the one speed that flies the arc in all the time left, without the final SETTLE_S at nominal
function Release:required_plain(rem, rho, left_s, laps)
  if self.windy then
    local n, share, along, cross = self:arc(rem, laps)
    return self:solve_tas(1, n, share, along, cross, rho, left_s)
  end
  return (rem + TWO_PI * laps) * rho / left_s
end

-- fits with the settle: most room; fits if the settle is shortened: most room, below every fit;
-- neither: closest to nominal
function Release:choose_laps(rem, rho, left_s)
  if left_s <= 0 then return 0 end
  local best_k, best_score = 0, -math.huge
  for k = 0, 1 + math.floor(left_s * self.hi / (TWO_PI * rho)) do
    local v = self:required(rem, rho, left_s, k)
    local margin = math.min(v - self.lo, self.hi - v)
    local score
    if margin >= 0 then
      score = margin
    else
      local w = v
      if left_s > SETTLE_S + FREEZE_S then w = self:required_plain(rem, rho, left_s, k) end
      local reach = math.min(w - self.lo, self.hi - w)
      if reach >= 0 then score = -1e3 + reach else score = -1e6 - math.abs(v - self.nominal) end
    end
    if score > best_score then best_k, best_score = k, score end
  end
  return best_k
end

function Release:speed(t_s, v)
  if t_s - self.last_cmd_t < self.every then return nil end
  self.last_cmd_t = t_s
  if self.last_speed ~= nil and math.abs(v - self.last_speed) < 0.02 then return nil end
  self.last_speed = v
  return v
end

-- ----------------------------------------------------------------- keeper.py

local Keeper = {}
Keeper.__index = Keeper

-- px, py: waypoints S .. target (local m); eta (s); eas: per leg (leg i ends at waypoint i + 1)
function Keeper.new(px, py, eta, eas, arrival_s, lo, hi, before)
  local s = setmetatable({}, Keeper)
  s.px, s.py, s.eta, s.eas, s.T, s.lo, s.hi, s.before = px, py, eta, eas, arrival_s, lo, hi, before
  s.n = #px
  s.max_scale, s.stop_before_s, s.resend_s = R.keeper_max_scale, R.keeper_stop_before_s, R.keeper_resend_s
  s.rho_tau_s, s.rho_window_s = R.keeper_rho_tau_s, R.keeper_rho_window_s
  s.last, s.last_leg, s.last_t = nil, nil, -math.huge
  s.lateness_s, s.rho, s.ref = nil, 1.0, nil
  return s
end

-- tau on leg `leg` (0-based as in Python: waypoint leg-1 -> leg); Lua arrays are 1-based
function Keeper:schedule_time_s(leg, x, y)
  local ax, ay, bx, by = self.px[leg], self.py[leg], self.px[leg + 1], self.py[leg + 1]
  local dx, dy = bx - ax, by - ay
  local length = hypot(dx, dy)
  local usable = math.max(length - self.before[leg + 1], 1e-6)
  local along = ((x - ax) * dx + (y - ay) * dy) / math.max(length, 1e-9)
  local f = clamp(along / usable, 0.0, 1.0)
  return self.eta[leg] + f * (self.eta[leg + 1] - self.eta[leg])
end

-- Python's round(v, 2): the correctly rounded decimal of the binary value (printf's rounding), read
-- back; floor(v * 100 + 0.5) differs at the last bit and then flips the 0.05 m/s resend test
local function round2(v) return tonumber(string.format("%.2f", v)) end

function Keeper:update(t_s, x, y, leg)
  if not (leg >= 1 and leg < self.n) then return nil end
  local tau = self:schedule_time_s(leg, x, y)
  self:measure(t_s, tau, leg)
  self.lateness_s = t_s - tau
  local remaining = self.T - tau
  if remaining <= self.stop_before_s then return nil end
  local scale = remaining / math.max(remaining - self.lateness_s, 1e-3) / self.rho
  scale = clamp(scale, 1.0 - self.max_scale, 1.0 + self.max_scale)
  local eas = round2(clamp(self.eas[leg] * scale, self.lo, self.hi))
  local new_leg = leg ~= self.last_leg
  if new_leg or self.last == nil or math.abs(eas - self.last) >= 0.05 or t_s - self.last_t >= self.resend_s then
    self.last, self.last_leg, self.last_t = eas, leg, t_s
    return eas
  end
  return nil
end

function Keeper:measure(t_s, tau, leg)
  local ratio = 1.0
  if self.last ~= nil and self.last_leg == leg then ratio = self.last / self.eas[leg] end
  if self.ref == nil or self.ref[1] ~= leg then
    self.ref = { leg, t_s, tau, ratio }
    return
  end
  local t0, tau0, ratio0 = self.ref[2], self.ref[3], self.ref[4]
  local dt = t_s - t0
  if dt < self.rho_window_s then return end
  local sample = (tau - tau0) / dt / ratio0
  if 0.5 < sample and sample < 1.5 then
    local a = math.min(1.0, dt / self.rho_tau_s)
    self.rho = self.rho + a * (sample - self.rho)
  end
  self.ref = { leg, t_s, tau, ratio }
end

-- ----------------------------------------------------------------- on the vehicle

local P = {}
local PARAM_NAMES = { "WEEK", "TOW", "LAPS", "GRACE", "KEEP" }
local PARAM_DEFAULTS = { -1.0, -1.0, C.miss_laps, C.grace_s, 1.0 }
assert(param:add_table(C.param_key, C.param_prefix, #PARAM_NAMES), "cmpio: param table key in use")
for i, n in ipairs(PARAM_NAMES) do
  assert(param:add_param(C.param_key, i, n, PARAM_DEFAULTS[i]), "cmpio: cannot add " .. C.param_prefix .. n)
end
local function pget(n) return param:get(C.param_prefix .. n) end

local function location(lat_e7, lng_e7)
  local l = Location()
  l:lat(lat_e7)
  l:lng(lng_e7)
  return l
end

local REF = location(C.ref_lat_e7, C.ref_lng_e7)
local HOLD = C.hold
local GATE_TIME_S = -C.run_in_s

-- the keeper's waypoints in the frame the vehicle measures its position in (module docstring)
local function to_local(loc)
  local ne = REF:get_distance_NE(loc)
  return C.ref_x + ne:y(), C.ref_y + ne:x()
end

local KPX, KPY = {}, {}
if C.keeper then
  for i = 1, #C.keeper.lat_e7 do
    KPX[i], KPY[i] = to_local(location(C.keeper.lat_e7[i], C.keeper.lng_e7[i]))
  end
end

local S = {
  phase = "wait", captured = false, along_since = nil, controller = nil, keeper = nil,
  start = nil, release_sent_s = math.huge, last_eas = -math.huge, last_eas_s = -math.huge,
  arrived = false, said = {}, last_report_ms = -1e9, lateness_s = 0.0,
}
local PHASE_CODE = { wait = 0, hold = 1, locked = 2, released = 3, keeping = 4, arrived = 5,
                     missed = -1, past = -2, nostart = -3, gpslost = -4 }

local aux_id = arming:get_aux_auth_id()

local function say(sev, key, text)
  if S.said[key] then return end
  S.said[key] = true
  gcs:send_text(sev, "CMT " .. C.name .. ": " .. text)
end

-- the start as (week, integer seconds of week, fraction) or nil
local function start_setting()
  local week, tow = pget("WEEK"), pget("TOW")
  if week == nil or tow == nil or week < 1 or tow < 0 or tow >= 604800 then return nil end
  local whole = math.floor(tow)
  return { week = math.floor(week), whole = whole, frac = tow - whole, tow = tow }
end

-- route time now (s since the start t0) from GPS time, or nil without a 3D fix and GPS week
local function route_time_s(st)
  local i = gps:primary_sensor()
  if gps:status(i) < 3 then return nil end
  local week = gps:time_week(i)
  if week == nil or week < 1 then return nil end
  local dweek = week - st.week
  if dweek > 1 or dweek < -1 then return dweek * 604800.0 end  -- far off: int32 milliseconds would wrap
  local since_fix = millis():toint() - gps:last_fix_time_ms(i):toint()
  local dms = dweek * WEEK_MS + (gps:time_week_ms(i):toint() - st.whole * 1000) + since_fix
  return dms / 1000.0 - st.frac
end

local function command_eas(eas)
  gcs:run_command_int(MAV_CMD_DO_CHANGE_SPEED, { p1 = 0, p2 = eas, p3 = -1 })
end

-- pre-arm messages: ArduPilot keeps 42 characters of an aux-auth message ("CMT: " included)
local function prearm(st, now)
  if aux_id == nil then return end
  local why = nil
  if st == nil then
    why = "no start (" .. C.param_prefix .. "WEEK/" .. C.param_prefix .. "TOW)"
  elseif now == nil then
    why = "no GPS time"
  elseif now >= GATE_TIME_S then
    why = string.format("start %.0f s in the past", now)
  else
    local lo, hi = param:get("AIRSPEED_MIN"), param:get("AIRSPEED_MAX")
    local fs_gcs, fs_long = param:get("FS_GCS_ENABL"), param:get("FS_LONG_ACTN")
    if lo ~= C.airspeed_min or hi ~= C.airspeed_max then
      why = string.format("AIRSPEED_MIN/MAX %g/%g, plan %g/%g", lo or -1, hi or -1, C.airspeed_min,
                          C.airspeed_max)
    elseif fs_gcs ~= nil and fs_gcs ~= 0 and fs_long ~= nil and fs_long ~= 0 then
      -- a lost link would take the vehicle out of AUTO (RTL, glide...) across the others' slots
      why = "lost link ends AUTO: FS_LONG_ACTN"
    end
  end
  if why then arming:set_aux_auth_failed(aux_id, "CMT: " .. why) else arming:set_aux_auth_passed(aux_id) end
end

local function report(now)
  local ms = millis():toint()
  if ms - S.last_report_ms < 1000 then return end
  S.last_report_ms = ms
  gcs:send_named_float("CMT_PH", PHASE_CODE[S.phase])
  gcs:send_named_float("CMT_LATE", S.lateness_s)
  if now then gcs:send_named_float("CMT_T", now) end
end

local function step()
  local st = start_setting()
  local now = st and route_time_s(st) or nil
  if not arming:is_armed() then
    prearm(st, now)
    return now
  end
  if vehicle:get_mode() ~= MODE_AUTO then return now end
  local pos, vel = ahrs:get_position(), ahrs:get_velocity_NED()
  if pos == nil or vel == nil then return now end
  local x, y = to_local(pos)
  local ve, vn = vel:y(), vel:x()
  local gs = hypot(ve, vn)
  local seq = mission:get_current_nav_index()
  local c = S.controller

  if seq == C.hold_seq and not S.captured then
    if along_hold_circle(HOLD, x, y, ve, vn) then
      if S.along_since == nil then
        S.along_since = millis():toint()
      elseif millis():toint() - S.along_since >= ESTABLISHED_S * 1000 then
        S.captured = true
        S.phase = "hold"
        say(SEV_INFO, "captured", "hold captured")
      end
    else
      S.along_since = nil
    end
  end

  -- a new start before the release moves the whole schedule: start the phase lock again
  if c ~= nil and c.released_at_s == nil and (st == nil or st.tow ~= S.start.tow or st.week ~= S.start.week) then
    S.controller, c = nil, nil
    S.said = {}
    S.phase = S.captured and "hold" or "wait"
  end
  if st == nil and S.captured and c == nil then
    S.phase = "nostart"
    say(SEV_WARNING, "nostart", "no start time: holding")
  end

  if S.captured and c == nil and st ~= nil and seq == C.hold_seq then
    if now == nil then
      S.phase = "gpslost"
      say(SEV_WARNING, "gpslost", "no GPS time: holding")
    elseif now >= GATE_TIME_S then
      S.phase = "past"
      say(SEV_WARNING, "past", string.format("start %.0f s in the past: holding", now))
    elseif GATE_TIME_S - now > C.lock_laps * C.lap_s then
      S.phase = "hold"  -- the start is far: hold at the mission's speed until LOCK_LAPS laps before it
      say(SEV_INFO, "waiting", string.format("start in %.0f s: holding", -now))
    else
      S.start = st
      c = Release.new(HOLD, GATE_TIME_S, C.nominal_tas_mps, C.min_tas_mps, C.max_tas_mps)
      S.controller = c
      S.phase = "locked"
      say(SEV_INFO, "locked", string.format("start in %.0f s: phase lock", -now))
    end
  end

  if c ~= nil and c.released_at_s == nil and seq == C.hold_seq and S.phase ~= "missed" then
    if now == nil then
      S.phase = "gpslost"
      say(SEV_WARNING, "gpslost", "GPS time lost: holding, no release")
    elseif now > GATE_TIME_S + pget("LAPS") * C.lap_s + pget("GRACE") then
      S.phase = "missed"
      say(SEV_WARNING, "missed", string.format("release missed by %.0f s: holding", now - GATE_TIME_S))
    else
      S.phase = "locked"
      local tas, release = c:update(now, x, y, gs)
      if tas ~= nil then
        local k = C.eas2tas_hold
        local eas = clamp(round2(tas / k), math.ceil(C.min_tas_mps / k * 100) / 100,
                          math.floor(C.max_tas_mps / k * 100) / 100)
        if math.abs(eas - S.last_eas) >= SPEED_DEADBAND_MPS or now - S.last_eas_s >= SPEED_REFRESH_S then
          command_eas(eas)
          S.last_eas, S.last_eas_s = eas, now
        end
      end
      if c.laps_left ~= nil then  -- the gate time at the present ground speed, against the planned one
        local to_gate_m = (c:remaining_arc_rad(x, y) + TWO_PI * c.laps_left) * c.radius_est
        S.lateness_s = now + to_gate_m / math.max(gs, 1.0) - c.gate_time_s
      end
      if release then
        mission:set_current_cmd(C.release_seq)
        S.release_sent_s = now
        S.phase = "released"
        S.lateness_s = c.release_error_s
        gcs:send_text(SEV_NOTICE, string.format("CMT %s: released, predicted gate error %+.2f s", C.name,
                                                c.release_error_s))
      end
    end
  elseif c ~= nil and c.released_at_s ~= nil and seq == C.hold_seq and now ~= nil
      and now - S.release_sent_s > RELEASE_RESEND_S then
    mission:set_current_cmd(C.release_seq)
    S.release_sent_s = now
  end

  if C.keeper and pget("KEEP") > 0 and c ~= nil and c.released_at_s ~= nil and seq > C.keeper.seqs[1]
      and not S.arrived and now ~= nil then
    if S.keeper == nil then
      local k = C.keeper
      S.keeper = Keeper.new(KPX, KPY, k.eta_s, k.leg_eas_mps, k.arrival_s, k.eas_lo, k.eas_hi, k.before_m)
    end
    local leg = #C.keeper.seqs  -- past the target: no leg (Python: len(seqs))
    for i, s in ipairs(C.keeper.seqs) do
      if s >= seq then leg = i - 1 break end
    end
    local eas = S.keeper:update(now, x, y, leg)
    if eas ~= nil then command_eas(eas) end
    if S.keeper.lateness_s then S.lateness_s = S.keeper.lateness_s end
    S.phase = "keeping"
  end

  if not S.arrived and c ~= nil and c.released_at_s ~= nil
      and hypot(x - C.target_x, y - C.target_y) <= C.target_radius_m then
    S.arrived = true
    S.phase = "arrived"
    gcs:send_text(SEV_INFO, string.format("CMT %s: arrived, %+.2f s", C.name, now and (now - C.arrival_s) or 0))
  end
  return now
end

local function update()
  report(step())
  return update, PERIOD_MS
end

gcs:send_text(SEV_INFO, "CMT " .. C.name .. ": on-board timing loaded")
return update, PERIOD_MS
