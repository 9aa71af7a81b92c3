"""A MAVSDK 4 ground station on another link sees gyrovert's ATTITUDE (component 191), with the right values.

The virtual flight controller routes gyrovert's messages to its ground-station link (``--forward``),
as ArduPilot does for a companion computer; MAVSDK listens there. MAVSDK's telemetry
``attitude_euler`` would interleave every component's ATTITUDE, so the test reads ``MavlinkDirect``,
which says whose each message is.
"""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys

import numpy as np
import pytest

from gyrovert.estimator import quaternion
from gyrovert.sim.vfc.virtual_fc import synthetic_source
from tests.support.bridge_harness import ENV, ROOT, BridgeProcess, free_udp_port

mavsdk = pytest.importorskip("mavsdk")

DURATION_S = 6.0
BOOT_OFFSET_S = 7.0  # the virtual flight controller's boot time at the first sample (its default)


async def _listen(gcs_port: int, start_flight, seconds: float):
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync

    mavsdk.log_subscribe(lambda *_args: True)  # quiet
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    got = []
    async with Mavsdk(cfg) as m:
        await m.add_any_connection(f"udpin://127.0.0.1:{gcs_port}")
        proc = start_flight()
        system = await m.first_autopilot(timeout_s=10)
        assert system is not None, "MAVSDK found no autopilot"
        direct = MavlinkDirectAsync(system)

        async def collect():
            async for msg in direct.subscribe_message("ATTITUDE"):
                got.append((msg.system_id, msg.component_id, json.loads(msg.fields_json)))

        try:
            await asyncio.wait_for(collect(), seconds)
        except TimeoutError:
            pass
    return proc, got


def test_mavsdk_sees_gyrovert_attitude_from_component_191(tmp_path):
    bridge = BridgeProcess(tmp_path)
    gcs = free_udp_port()

    def start_flight():
        return subprocess.Popen(
            [sys.executable, "-m", "gyrovert.mavlink_bridge.cli", "vfc", "--mavlink", f"udpout:127.0.0.1:{bridge.port}",
             "--forward", f"udpout:127.0.0.1:{gcs}", "--synthetic", "wobble", "--duration-s", str(DURATION_S),
             "--quiet"], env=ENV, cwd=ROOT, stdout=subprocess.DEVNULL)

    proc, got = asyncio.run(_listen(gcs, start_flight, DURATION_S - 1.0))
    proc.wait(30)
    assert bridge.stop() == 0

    ours = [f for s, c, f in got if c == 191 and s == 1]
    autopilot_own = [f for s, c, f in got if c == 1]
    assert len(ours) > 100, f"{len(ours)} ATTITUDE from component 191 (of {len(got)})"
    assert autopilot_own, "the autopilot's own ATTITUDE should be there too (and told apart)"

    src = synthetic_source("wobble", DURATION_S, 200.0)  # what the flight controller flew (seed 0)
    roll_t, pitch_t, _ = quaternion.to_euler_array(src.q_true)
    errs = []
    for f in ours:
        i = int(round((f["time_boot_ms"] / 1000.0 - BOOT_OFFSET_S) * 200.0))
        assert 0 <= i < len(src)
        errs.append(max(abs(f["roll"] - roll_t[i]), abs(f["pitch"] - pitch_t[i])))
        assert np.isfinite([f["roll"], f["pitch"], f["yaw"], f["rollspeed"]]).all()
    assert np.degrees(max(errs)) < 3.0
