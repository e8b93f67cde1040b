"""Writes a simulated run as ROS 1 bags with ROS 1's own ``rosbag`` library (Debian's
python3-rosbag, python3-sensor-msgs, python3-nav-msgs): the independent reference of
tests/test_rosbag_ros1.py. Plain code for the system interpreter: no loomlab imports, no numpy.

    python3 ros1_native_writer.py INPUT_DIR --bag PATH COMPRESSION IMAGES [--bag ...]

``INPUT_DIR`` holds ``run.json`` (the camera, and per control tick the time in ns, the
odometry and the index of the frame taken then, if any) and per frame ``K.rgb`` (raw RGB rows),
``K.jpg`` and ``K.png`` (encoded by the test). Each ``--bag`` is written with chunks of
``COMPRESSION`` (``none``, ``bz2``, ``lz4``) and the frames ``IMAGES`` names (a comma list of
``rgb8``, ``jpeg``, ``png``):

- ``/odom`` (``nav_msgs/Odometry``) every tick;
- with every frame ``/camera/image_raw`` (``sensor_msgs/Image``, ``rgb8``),
  ``/camera/image_raw/compressed`` (``sensor_msgs/CompressedImage``, ``rgb8; jpeg compressed
  bgr8``, as image_transport names it), ``/camera/image_png/compressed`` (PNG) and
  ``/camera/camera_info`` (``sensor_msgs/CameraInfo``);
- ``/robot_description`` (``std_msgs/String``) once, latched;

with header stamps and receive times = the simulation time, and connection headers as
``rosbag record`` writes them (callerid, latching). Each bag is then read back with the same
library, and what it holds is printed as one JSON object, by path: the chunks' compression and
sizes, the start and end time, and per topic the type, the message count, the number of
connections and the frequency (``Bag.get_type_and_topic_info``).
"""

import argparse
import json
import math
import os
import sys

import genpy
import rosbag
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, RegionOfInterest
from std_msgs.msg import Header, String

COMPRESSIONS = {"none": rosbag.Compression.NONE, "bz2": rosbag.Compression.BZ2,
                "lz4": rosbag.Compression.LZ4}
CALLERS = {"/odom": "/rover_base", "/camera/image_raw": "/camera_driver",
           "/camera/image_raw/compressed": "/camera_driver",
           "/camera/image_png/compressed": "/camera_png", "/camera/camera_info": "/camera_driver",
           "/robot_description": "/robot_state_publisher"}
LATCHED = {"/robot_description"}
IMAGES = ("rgb8", "jpeg", "png")


def time_of(ns):
    return genpy.Time(ns // 10**9, ns % 10**9)


class Out:
    def __init__(self, path, compression):
        self.bag = rosbag.Bag(path, "w", compression=COMPRESSIONS[compression])
        self.seq = {}

    def put(self, topic, msg, ns):
        """``msg`` received at ``ns``, with the connection header of ``rosbag record``."""
        cls = type(msg)
        header = {"callerid": CALLERS[topic], "latching": "1" if topic in LATCHED else "0",
                  "md5sum": cls._md5sum, "message_definition": cls._full_text,
                  "topic": topic, "type": cls._type}
        self.bag.write(topic, msg, time_of(ns), connection_header=header)

    def header(self, topic, ns, frame_id):
        seq = self.seq[topic] = self.seq.get(topic, -1) + 1
        return Header(seq=seq, stamp=time_of(ns), frame_id=frame_id)

    def close(self):
        self.bag.close()


def odometry(out, ns, x, y, theta, v, omega):
    m = Odometry(header=out.header("/odom", ns, "odom"), child_frame_id="base_link")
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    m.pose.pose.orientation.z = math.sin(theta / 2)
    m.pose.pose.orientation.w = math.cos(theta / 2)
    m.twist.twist.linear.x, m.twist.twist.angular.z = v, omega
    out.put("/odom", m, ns)


def camera_info(out, ns, cam):
    fx, fy, cx, cy = cam["fx"], cam["fy"], cam["cx"], cam["cy"]
    m = CameraInfo(header=out.header("/camera/camera_info", ns, "camera"),
                   height=cam["height"], width=cam["width"], distortion_model="plumb_bob",
                   D=[0.0] * 5, K=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                   R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                   P=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
                   binning_x=0, binning_y=0, roi=RegionOfInterest())
    out.put("/camera/camera_info", m, ns)


def frame(out, ns, cam, stem, images):
    w, h = cam["width"], cam["height"]
    if "rgb8" in images:
        with open(stem + ".rgb", "rb") as f:
            rgb = f.read()
        if len(rgb) != w * h * 3:
            raise SystemExit(f"{stem}.rgb: {len(rgb)} bytes, not {w}x{h}x3")
        topic = "/camera/image_raw"
        out.put(topic, Image(header=out.header(topic, ns, "camera"), height=h, width=w,
                             encoding="rgb8", is_bigendian=0, step=w * 3, data=rgb), ns)
    for kind, topic, ext in (("jpeg", "/camera/image_raw/compressed", ".jpg"),
                             ("png", "/camera/image_png/compressed", ".png")):
        if kind not in images:
            continue
        fmt = f"rgb8; {kind} compressed bgr8"
        with open(stem + ext, "rb") as f:
            data = f.read()
        out.put(topic, CompressedImage(header=out.header(topic, ns, "camera"), format=fmt,
                                       data=data), ns)


def write(run, input_dir, path, compression, images):
    cam = run["camera"]
    out = Out(path, compression)
    try:
        ticks = run["ticks"]
        out.put("/robot_description", String(data=run["robot_description"]), ticks[0]["ns"])
        for tick in ticks:
            ns = tick["ns"]
            odometry(out, ns, *tick["odom"])
            if tick["frame"] is not None:
                frame(out, ns, cam, os.path.join(input_dir, str(tick["frame"])), images)
                camera_info(out, ns, cam)
    finally:
        out.close()


def describe(path):
    with rosbag.Bag(path) as bag:
        info = bag.get_type_and_topic_info()
        chunks = bag.get_compression_info()
        return {
            "path": path, "compression": chunks.compression,
            "uncompressed": chunks.uncompressed, "compressed": chunks.compressed,
            "chunks": len(bag._chunks),
            "start_s": bag.get_start_time(), "end_s": bag.get_end_time(),
            "messages": bag.get_message_count(),
            "topics": {t: {"type": v.msg_type, "messages": v.message_count,
                           "connections": v.connections, "frequency": v.frequency}
                       for t, v in info.topics.items()},
        }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("input_dir")
    ap.add_argument("--bag", nargs=3, action="append", required=True,
                    metavar=("PATH", "COMPRESSION", "IMAGES"))
    args = ap.parse_args(argv)
    with open(os.path.join(args.input_dir, "run.json")) as f:
        run = json.load(f)
    result = {}
    for path, compression, images in args.bag:
        kinds = set(images.split(","))
        if compression not in COMPRESSIONS or not kinds <= set(IMAGES):
            ap.error(f"--bag {path} {compression} {images}: compression one of "
                     f"{', '.join(COMPRESSIONS)}, images of {', '.join(IMAGES)}")
        write(run, args.input_dir, path, compression, kinds)
        result[path] = describe(path)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
