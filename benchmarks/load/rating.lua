-- wrk script: PUT a rating with a unique rating id to a trial nobody has rated yet.
-- The benchmark writes one line per trial to the file named by WRK_TRIALS: "<session id> <token> <trial id>".
-- Each wrk thread takes every n-th line (n = number of threads), so no two requests share a trial, and
-- counts the 2xx / 409 / other answers it gets.

local threads = {}
local counter = 0

function setup(thread)
  counter = counter + 1
  thread:set("tid", counter)
  table.insert(threads, thread)
end

function init(args)
  nthreads = #args > 0 and tonumber(args[1]) or 2
  lines = {}
  local i = 0
  for line in io.lines(os.getenv("WRK_TRIALS")) do
    if i % nthreads == (tid - 1) then
      local sid, token, trial = line:match("^(%S+) (%S+) (%S+)$")
      table.insert(lines, {sid, token, trial})
    end
    i = i + 1
  end
  next_line = 1
  ok, conflicts, other, exhausted = 0, 0, 0, 0
end

function request()
  local item = lines[next_line]
  if item == nil then
    exhausted = exhausted + 1
    item = lines[1]  -- out of trials: this resend will be a 409 and shows up in the counts
  end
  next_line = next_line + 1
  local body = string.format(
    '{"rating_id":"wrk%d-%08d-%s","score":%d,"response_time_ms":1500,"interaction":{"rotations":2,"zooms":1,"time_on_trial_ms":4000}}',
    tid, next_line, item[3], next_line % 11)
  return wrk.format("PUT", "/api/sessions/" .. item[1] .. "/trials/" .. item[3] .. "/rating",
    {["Content-Type"] = "application/json", ["Authorization"] = "Bearer " .. item[2]}, body)
end

function response(status, headers, body)
  if status == 200 or status == 201 then ok = ok + 1
  elseif status == 409 then conflicts = conflicts + 1
  else other = other + 1 end
end

function done(summary, latency, requests)
  local t_ok, t_conf, t_other, t_exh = 0, 0, 0, 0
  for _, thread in ipairs(threads) do
    t_ok = t_ok + thread:get("ok")
    t_conf = t_conf + thread:get("conflicts")
    t_other = t_other + thread:get("other")
    t_exh = t_exh + thread:get("exhausted")
  end
  io.write(string.format("LUA ok=%d conflicts=%d other=%d exhausted=%d\n", t_ok, t_conf, t_other, t_exh))
end
