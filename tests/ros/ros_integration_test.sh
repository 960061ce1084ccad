#!/usr/bin/env bash
# The whole loop under roscore: verge_sim_node (the rendered simulated head and the walking
# robot) and verge_node (the localiser behind RosHeadDriver) talk over ROS topics; the walk
# client checks each fix against the ground truth and the TF tree; a rosbag of the run is
# re-checked offline (check_bag.py). verge_node is configured as a robot is: the robot file
# beside the walk's scene and a calibrated-head file, here the simulated head's true
# calibration, which verge_sim_node writes (~true_head_calibration).
#   ros_integration_test.sh BIN_DIR WALK.json OUT_DIR [STOPS]
set -euo pipefail
bin="$1" walk="$2" out="$3" stops="${4:-2}"
here="$(cd "$(dirname "$0")" && pwd)"
PY=/usr/bin/python3  # the system interpreter that carries rospy
rm -rf "$out" && mkdir -p "$out"
scene="$($PY -c 'import json,os,sys; w=sys.argv[1]; print(os.path.join(os.path.dirname(os.path.abspath(w)), json.load(open(w))["scene"]))' "$walk")"

# A private master on a free port, so parallel runs and a user's roscore do not interfere.
port=$($PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
export ROS_MASTER_URI="http://127.0.0.1:$port" ROS_HOSTNAME=127.0.0.1
export ROS_HOME="$out/ros_home" ROS_LOG_DIR="$out/log"
export PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}"
pids=()
# The C++ recorder itself: the rosbag wrapper mishandles SIGINT under Python 3.11.
rosbag_record=/usr/lib/rosbag/record
[ -x "$rosbag_record" ] || { echo "ros_integration: $rosbag_record missing (librosbag-dev)" >&2; exit 1; }
cleanup() {
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  sleep 1
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
}
trap cleanup EXIT

start=$(date +%s.%N)
roscore -p "$port" >"$out/roscore.log" 2>&1 & pids+=($!)
for _ in $(seq 100); do
  $PY -c 'import rosgraph,sys; sys.exit(0 if rosgraph.is_master_online() else 1)' && break
  sleep 0.2
done
robot="$(dirname "$scene")/robot.json"
true_head="$out/true_head.json"
"$bin/verge_sim_node" _sequence:="$walk" _stops:="$stops" _true_head_calibration:="$true_head" \
  >"$out/sim.log" 2>&1 & pids+=($!)
for _ in $(seq 300); do [ -f "$true_head" ] && break; sleep 0.2; done
[ -f "$true_head" ] || { echo "ros_integration: verge_sim_node wrote no $true_head" >&2; exit 1; }
"$bin/verge_node" _robot:="$robot" _head_calibration:="$true_head" >"$out/node.log" 2>&1 & pids+=($!)
"$rosbag_record" -O "$out/run.bag" /verge_node/pose /verge_node/status /verge_sim_node/truth /odom \
  /tf __name:=verge_recorder >"$out/rosbag.log" 2>&1 & recorder=$!
pids+=($recorder)

status=0
$PY "$here/walk_client.py" --walk "$walk" --stops "$stops" --out "$out/report.json" || status=1
kill -INT "$recorder"
wait "$recorder" 2>/dev/null || true
$PY "$here/check_bag.py" "$out/run.bag" --expect "$stops" || status=1
end=$(date +%s.%N)
echo "ros_integration: wall time $($PY -c "print(round($end - $start, 1))") s, status $status"
exit $status
