#!/usr/bin/python3
"""Re-checks a rosbag of the integration run offline: every published pose against the
simulator's ground truth at its stamp, the map -> odom sent after it composed with the
odometry at the same stamp (REP-105), and one status message per fix. Exit 1 on a failure."""
import argparse
import bisect
import json
import math
import sys

import rosbag

import rosgeom

parser = argparse.ArgumentParser()
parser.add_argument("bag")
parser.add_argument("--expect", type=int, required=True, help="number of fixes in the run")
parser.add_argument("--max-translation-mm", type=float, default=5.0)
parser.add_argument("--max-rotation-deg", type=float, default=0.1)
args = parser.parse_args()

poses, statuses, truth, odom, map_odom = [], [], [], [], []
with rosbag.Bag(args.bag) as bag:
    for topic, msg, t in bag.read_messages(
            topics=["/verge_node/pose", "/verge_node/status", "/verge_sim_node/truth", "/odom",
                    "/tf"]):
        if topic == "/verge_node/pose":
            poses.append((msg.header.stamp.to_sec(), rosgeom.from_msg_pose(msg.pose.pose),
                          t.to_sec()))
        elif topic == "/verge_node/status":
            statuses.append(json.loads(msg.data))
        elif topic == "/verge_sim_node/truth":
            truth.append((msg.header.stamp.to_sec(), rosgeom.from_msg_pose(msg.pose)))
        elif topic == "/odom":
            odom.append((msg.header.stamp.to_sec(), rosgeom.from_msg_pose(msg.pose.pose)))
        else:
            for tf in msg.transforms:
                if tf.header.frame_id == "map" and tf.child_frame_id == "odom":
                    map_odom.append((t.to_sec(), rosgeom.from_msg_transform(tf.transform)))

failures = []


def at(series, stamp):
    """The last entry of a time-sorted series at or before stamp."""
    keys = [s[0] for s in series]
    i = bisect.bisect_right(keys, stamp + 1e-9) - 1
    return series[i][1] if i >= 0 else None


if len(poses) != args.expect:
    failures.append("%d poses in the bag, expected %d" % (len(poses), args.expect))
if len(statuses) != args.expect or not all(s["usable"] for s in statuses):
    failures.append("status messages: %s" % [s["status"] for s in statuses])
for k, (stamp, estimate, received) in enumerate(poses):
    t = at(truth, stamp)
    o = at(odom, stamp)
    mo = at(map_odom, received + 1.0)  # the correction sent with (just after) the pose
    if t is None or o is None or mo is None:
        failures.append("fix %d: no truth, odometry or map->odom in the bag" % k)
        continue
    et, er = rosgeom.error(estimate, t)
    ct, cr = rosgeom.error(rosgeom.compose(mo, o), estimate)
    print("bag fix %d: error %.3f mm %.4f deg; map->odom * odom->base_link - pose %.2e m" %
          (k, et * 1e3, math.degrees(er), ct))
    if et * 1e3 > args.max_translation_mm or math.degrees(er) > args.max_rotation_deg:
        failures.append("fix %d: error %.3f mm %.4f deg" % (k, et * 1e3, math.degrees(er)))
    if ct > 1e-6 or cr > 1e-6:
        failures.append("fix %d: map->odom * odom->base_link differs from the pose by %.2e m" %
                        (k, ct))
for f in failures:
    print("FAIL: " + f, file=sys.stderr)
sys.exit(1 if failures else 0)
