#!/usr/bin/python3
"""Walks the simulated robot through the stops of a walk under roscore and checks every fix
of verge_node against the simulator's ground truth and the TF tree (map -> odom ->
base_link, map -> base_link_truth). Writes a JSON report; exit 1 on a failed check."""
import argparse
import json
import math
import sys
import time

import rospy
import tf2_ros
import yaml
from geometry_msgs.msg import PoseWithCovarianceStamped
from std_srvs.srv import Trigger

import rosgeom

parser = argparse.ArgumentParser()
parser.add_argument("--walk", required=True)
parser.add_argument("--stops", type=int, required=True)
parser.add_argument("--out", required=True)
parser.add_argument("--max-translation-mm", type=float, default=5.0)
parser.add_argument("--max-rotation-deg", type=float, default=0.1)
args = parser.parse_args(rospy.myargv()[1:])

rospy.init_node("verge_walk_client")
walk = json.load(open(args.walk))
buffer = tf2_ros.Buffer(rospy.Duration(120.0))
listener = tf2_ros.TransformListener(buffer)
poses = []
rospy.Subscriber("/verge_node/pose", PoseWithCovarianceStamped, poses.append)
initial_pub = rospy.Publisher("/initialpose", PoseWithCovarianceStamped, queue_size=1, latch=True)
for service in ("/verge_sim_node/next_stop", "/verge_node/localize"):
    rospy.wait_for_service(service, timeout=120.0)
next_stop = rospy.ServiceProxy("/verge_sim_node/next_stop", Trigger)
localize = rospy.ServiceProxy("/verge_node/localize", Trigger)


def lookup(parent, child, timeout=2.0):
    tf = buffer.lookup_transform(parent, child, rospy.Time(0), rospy.Duration(timeout))
    return rosgeom.from_msg_transform(tf.transform)


failures = []
stops = []
started = time.time()
for k in range(args.stops):
    reply = next_stop()
    if not reply.success:
        failures.append("stop %d: next_stop: %s" % (k, reply.message))
        break
    rospy.sleep(0.5)  # odometry at the new stop reaches verge_node
    truth = lookup("map", "base_link_truth")
    if k == 0:
        # RViz's "2D pose estimate": the walk's first guess (truth + initial_guess error).
        g = walk["initial_guess"]
        rpy = rosgeom.to_rpy(truth[1])
        guess = rosgeom.from_rpy(
            [truth[0][i] + g["error_xyz"][i] for i in range(3)],
            [rpy[i] + math.radians(g["error_rpy_deg"][i]) for i in range(3)])
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = "map"
        msg.header.stamp = rospy.Time.now()
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = guess[0]
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = guess[1]
        st, sr = g["sigma_translation_m"], math.radians(g["sigma_rotation_deg"])
        for i in range(6):
            msg.pose.covariance[i * 7] = (st if i < 3 else sr) ** 2
        initial_pub.publish(msg)
        rospy.sleep(0.5)
    before = len(poses)
    t0 = time.time()
    reply = localize()
    fix_s = time.time() - t0
    status = json.loads(reply.message)
    entry = {"stop": k, "status": status["status"], "reason": status["reason"],
             "junctions_used": status["junctions_used"], "fix_wall_s": fix_s}
    if not reply.success:
        failures.append("stop %d: %s (%s)" % (k, status["status"], status["reason"]))
        stops.append(entry)
        continue
    deadline = time.time() + 5.0
    while len(poses) == before and time.time() < deadline:
        rospy.sleep(0.05)
    if len(poses) == before:
        failures.append("stop %d: no pose published" % k)
        stops.append(entry)
        continue
    pose = poses[-1]
    estimate = rosgeom.from_msg_pose(pose.pose.pose)
    et, er = rosgeom.error(estimate, truth)
    rospy.sleep(0.2)  # the new map -> odom reaches the buffer
    chain = rosgeom.compose(lookup("map", "odom"), lookup("odom", "base_link"))
    ct, cr = rosgeom.error(chain, truth)
    cov = pose.pose.covariance
    entry.update({"error_mm": et * 1e3, "error_deg": math.degrees(er),
                  "tf_chain_error_mm": ct * 1e3, "tf_chain_error_deg": math.degrees(cr),
                  "sigma_mm": 1e3 * math.sqrt(cov[0] + cov[7] + cov[14]),
                  "frame_id": pose.header.frame_id})
    stops.append(entry)
    print("stop %d %s error %.3f mm %.4f deg (tf chain %.3f mm) sigma %.3f mm, %d junctions, "
          "%.1f s" % (k, status["status"], et * 1e3, math.degrees(er), ct * 1e3,
                      entry["sigma_mm"], status["junctions_used"], fix_s), flush=True)
    if pose.header.frame_id != "map":
        failures.append("stop %d: pose in frame '%s'" % (k, pose.header.frame_id))
    for name, t, r in (("pose", et, er), ("tf chain", ct, cr)):
        if t * 1e3 > args.max_translation_mm or math.degrees(r) > args.max_rotation_deg:
            failures.append("stop %d: %s error %.3f mm %.4f deg over %.1f mm / %.2f deg" %
                            (k, name, t * 1e3, math.degrees(r), args.max_translation_mm,
                             args.max_rotation_deg))

# The TF tree: map -> odom -> base_link (verge_node, the odometry) and map -> base_link_truth.
frames_yaml = buffer.all_frames_as_yaml()
open(args.out.replace(".json", "_frames.yaml"), "w").write(frames_yaml)
# tf_echo-style lines of the final transforms.
with open(args.out.replace(".json", "_tf_echo.txt"), "w") as echo:
    for parent, child in (("map", "odom"), ("odom", "base_link"), ("map", "base_link"),
                          ("map", "base_link_truth")):
        try:
            t, q = lookup(parent, child)
            rpy = [math.degrees(a) for a in rosgeom.to_rpy(q)]
            echo.write("%s -> %s: Translation [%.4f, %.4f, %.4f] RPY (degree) [%.3f, %.3f, %.3f]\n"
                       % ((parent, child) + tuple(t) + tuple(rpy)))
        except Exception as e:  # noqa: BLE001 - reported as a failure below
            failures.append("TF lookup %s -> %s: %s" % (parent, child, e))
frames = yaml.safe_load(frames_yaml) or {}
tree = {child: info.get("parent") for child, info in frames.items()}
for child, parent in (("odom", "map"), ("base_link", "odom"), ("base_link_truth", "map")):
    if tree.get(child) != parent:
        failures.append("TF: parent of %s is %s, expected %s" % (child, tree.get(child), parent))
errors = [s["error_mm"] for s in stops if "error_mm" in s]
report = {"stops": stops, "tf_tree": tree, "failures": failures,
          "walk_wall_s": time.time() - started,
          "rms_error_mm": math.sqrt(sum(e * e for e in errors) / len(errors)) if errors else None}
json.dump(report, open(args.out, "w"), indent=2)
print("TF tree: " + ", ".join("%s -> %s" % (p, c) for c, p in sorted(tree.items())))
for f in failures:
    print("FAIL: " + f, file=sys.stderr)
sys.exit(1 if failures else 0)
