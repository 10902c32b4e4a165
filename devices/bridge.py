#!/usr/bin/env python3
"""A telerun device bridge in Python (iceoryx2 0.10 from PyPI), acting as a device.

It publishes poses on ``telerun/device/NAME/pose`` (and announces each on the event service of
the same name, which drives ``telerun run --clock device``), and reads the forces telerun sends
on ``telerun/device/NAME/force``. The wire format is in devices/README.md.

As shipped it emulates a hand moving the handle on a small circle. For a real device, replace
``read_pose`` with the SDK's position/velocity read and ``apply_force`` with its force command
(keeping the force at zero when ``enable`` is 0).

    python3 devices/bridge.py --name omega --rate 1000 --seconds 10

Prints ``ready NAME`` once its services exist and, at the end, one JSON line: poses sent,
forces received, how many were enabled, the largest force magnitude and whether all were finite.
"""

import argparse
import ctypes
import json
import math
import sys
import time

import iceoryx2 as iox2


class DevicePose(ctypes.Structure):
    """telerun's DevicePose: 72 bytes, native endianness."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("position", ctypes.c_double * 3),
        ("velocity", ctypes.c_double * 3),
        ("buttons", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "DevicePose"


class DeviceForce(ctypes.Structure):
    """telerun's DeviceForce: 56 bytes, native endianness."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("pose_seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("force", ctypes.c_double * 3),
        ("enable", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "DeviceForce"


def read_pose(t: float, radius: float):
    """The emulated hand: a 1 Hz circle in the x-z plane. Position in m, velocity in m/s."""
    w = 2.0 * math.pi
    position = (radius * math.cos(w * t) - radius, 0.0, radius * math.sin(w * t))
    velocity = (-radius * w * math.sin(w * t), 0.0, radius * w * math.cos(w * t))
    return position, velocity


def apply_force(force, enable: int) -> None:
    """Where a real bridge commands the device; the emulation has nothing to do."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--name", required=True, help="the device NAME (--device shm:NAME)")
    parser.add_argument("--rate", type=float, default=1000.0, help="poses per second")
    parser.add_argument("--seconds", type=float, default=5.0, help="how long to run")
    parser.add_argument("--radius", type=float, default=0.01, help="circle radius, m")
    args = parser.parse_args()

    iox2.set_log_level(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    pose_name = iox2.ServiceName.new(f"telerun/device/{args.name}/pose")
    force_name = iox2.ServiceName.new(f"telerun/device/{args.name}/force")
    # Default service settings, as telerun's: any peer opening with defaults connects.
    poses = node.service_builder(pose_name).publish_subscribe(DevicePose).open_or_create()
    announce = node.service_builder(pose_name).event().open_or_create()
    forces = node.service_builder(force_name).publish_subscribe(DeviceForce).open_or_create()
    publisher = poses.publisher_builder().create()
    notifier = announce.notifier_builder().create()
    subscriber = forces.subscriber_builder().create()
    print(f"ready {args.name}", flush=True)

    stats = {"poses": 0, "forces": 0, "enabled": 0, "max_force_n": 0.0, "all_finite": True}
    period = 1.0 / args.rate
    start = time.monotonic()
    seq = 0
    while time.monotonic() - start < args.seconds:
        seq += 1
        position, velocity = read_pose(seq * period, args.radius)
        pose = DevicePose(
            seq=seq,
            stamp_ns=time.monotonic_ns(),
            position=(ctypes.c_double * 3)(*position),
            velocity=(ctypes.c_double * 3)(*velocity),
        )
        publisher.loan_uninit().write_payload(pose).send()
        notifier.notify()
        stats["poses"] += 1
        while True:
            sample = subscriber.receive()
            if sample is None:
                break
            force = sample.payload().contents
            values = list(force.force)
            apply_force(values, force.enable)
            stats["forces"] += 1
            stats["enabled"] += 1 if force.enable else 0
            stats["all_finite"] &= all(math.isfinite(v) for v in values)
            stats["max_force_n"] = max(stats["max_force_n"], math.sqrt(sum(v * v for v in values)))
        delay = start + seq * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    print(json.dumps(stats), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
