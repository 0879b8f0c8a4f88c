"""On a map whose origin is turned (a ROS yaw) the page draws the map frame: the joystick's
up is the page's up, the map frame's +y, whatever the yaw."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from fastapi.testclient import TestClient
from hypothesis import example, given, settings
from hypothesis import strategies as st

from varauto.interfaces.web.server import create_app
from varauto.interfaces.web.viewers import world_direction
from varauto.maps import load_map


@given(yaw=st.floats(-math.pi, math.pi), dx=st.floats(-1, 1), dy=st.floats(-1, 1))
@example(yaw=2.0, dx=2.2250738585e-313, dy=2.2250738585e-313)  # subnormal: 1e-12 absolute
@settings(deadline=None)
def test_a_map_frame_direction_turned_to_the_world_is_that_direction_in_the_map(
    room_map, yaw, dx, dy
) -> None:
    grid = replace(load_map(str(room_map)), origin=(2.0, -3.0), yaw=yaw)
    wx, wy = world_direction(grid, dx, dy)
    back = grid.to_map_frame(np.array([[2.0 + wx, -3.0 + wy]]))[0]
    assert np.allclose(back, [dx, dy], atol=1e-9)
    # the same length: to 1e-12 of it, or 1e-12 absolute where a tiny (subnormal) stick's
    # rounding has no relative precision left (hypothesis found one in a suite run)
    assert math.isclose(math.hypot(wx, wy), math.hypot(dx, dy), rel_tol=1e-12, abs_tol=1e-12)


def test_the_joystick_up_drives_the_robot_up_the_page_on_a_turned_map(
    make_config, room_text, tmp_path
) -> None:
    path = tmp_path / "turned.yaml"
    path.write_text(room_text.replace("resolution: 0.25\n",
                                      "resolution: 0.25\norigin: [2.0, -3.0, 2.0]\n"))
    grid = load_map(str(path))
    with TestClient(create_app(make_config(map=str(path), speed=4.0))) as client, \
            client.websocket_connect("/ws") as ws:
        hello = ws.receive_json()
        assert hello["scene"]["yaw"] == 2.0
        steered: list[np.ndarray] = []  # map-frame positions while the stick is held
        for _ in range(5000):
            msg = ws.receive_json()
            if msg["type"] != "frame":
                continue
            ws.send_json({"type": "joystick", "dx": 0.0, "dy": 1.0})  # the page's up
            if msg["steering"]:
                steered.append(grid.to_map_frame(np.array([[msg["pose"]["x"],
                                                             msg["pose"]["y"]]]))[0])
                if np.hypot(*(steered[-1] - steered[0])) > 0.6:
                    break
        du, dv = steered[-1] - steered[len(steered) // 2]  # once it has turned up the page
        assert dv > 0.2 and abs(du) < 0.2 * dv, (du, dv)
