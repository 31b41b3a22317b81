"""Per-task behaviour: DoorOpen's curriculum, the peg held in hand and its reward's shape, the 6 cm action inside
each task's workspace box, and the compiled OSC against robosuite's."""

import vt_robosuite  # first: sets MUJOCO_GL before MuJoCo loads

# isort: split

import numpy as np
import pytest

# ---------------------------------------------------------------- task specifics


def test_door_curriculum_starts_partly_open():
    closed = vt_robosuite.make("DoorOpen-v0", occlusion="none")
    opened = vt_robosuite.make("DoorOpen-v0", occlusion="none", curriculum=True)
    try:
        angles = []
        for s in range(5):
            _, info = closed.reset(seed=s)
            assert info["door_angle"] == 0.0
            _, info = opened.reset(seed=s)
            angles.append(info["door_angle"])
        assert max(angles) > 0.05 and max(angles) < 0.6
    finally:
        closed.close()
        opened.close()


def test_peg_starts_in_hand():
    from vt_robosuite.envs.peg_insertion import START_HEIGHT

    e = vt_robosuite.make("PegInsertion-v0", occlusion="none")
    try:
        task = e.unwrapped.sim_env
        for s in range(3):
            _, info = e.reset(seed=s)
            assert info["depth"] == 0.0
            assert abs(task.peg_tip()[2] - task.hole_top[2] - START_HEIGHT) < 0.002
            offset = task.peg_tip() - task.eef_pos
            for a in [(1, 0, 0), (0, -1, 0), (0, 0, 0)]:  # the peg moves with the hand, stays vertical
                e.step(np.array(a, dtype=np.float32))
                np.testing.assert_allclose(task.peg_tip() - task.eef_pos, offset, atol=1e-3)  # orientation held
    finally:
        e.close()


def test_peg_lowered_onto_the_table_beside_the_block_earns_less_than_at_the_start():
    """Outside the hole the tip's target height is the hole's top: lowering it past the top onto the table costs
    more than staying at the start height, so the table is no shortcut to the reward of depth (which only the hole
    gives). SLAC found each weaker version of this: docs/training.md."""
    from vt_robosuite.envs.peg_insertion import HOLE_DEPTH, START_HEIGHT, SUCCESS_DEPTH

    e = vt_robosuite.make("PegInsertion-v0", occlusion="none")
    try:
        task = e.unwrapped.sim_env
        seed = next(s for s in range(100) if e.reset(seed=s)[1]["xy_error"] > 0.09)  # clear of the block (6 cm)
        e.reset(seed=seed)
        heights, rewards = [], []
        for _ in range(6):  # straight down: 6 cm per step, the start is 5.35 cm above the top, the table 4 cm below
            _, reward, _, _, info = e.step(np.array([0, 0, -1], dtype=np.float32))
            heights.append(task.peg_tip()[2] - task.hole_top[2])
            rewards.append(reward)
        assert info["xy_error"] > 0.08 and heights[-1] < -HOLE_DEPTH + 0.005  # on the table beside the block
        at_start = -10 * (info["xy_error"] + START_HEIGHT + SUCCESS_DEPTH)
        assert rewards[-1] < at_start - 0.2  # 9.35 cm down from the start loses...
        assert rewards[-1] < max(rewards) - 0.3  # ...and less than the way down past the hole's top height
    finally:
        e.close()


# ---------------------------------------------------------------- action semantics, workspace boxes


def _drive(e, action, steps):
    task = e.unwrapped.sim_env
    moved = []
    for _ in range(steps):
        p0 = task.eef_pos
        e.step(np.asarray(action, dtype=np.float32))
        moved.append(float(np.linalg.norm(task.eef_pos - p0)))
    return moved


def _inside(task, tol=0.005):
    low, high = task.workspace
    return bool(np.all(task.eef_pos >= low - tol) and np.all(task.eef_pos <= high + tol))


@pytest.mark.parametrize(
    "task_id, corner, moves",
    [
        ("DoorOpen-v0", (1, -1, 0), [((-1, 0, 0), 4), ((0, 1, 0), 6)]),  # 25 cm deep, 40 cm wide
        ("PegInsertion-v0", (-1, -1, 1), [((1, 0, 0), 4), ((0, 1, 0), 3)]),  # 25 x 20 cm
    ],
)
def test_unit_action_moves_six_cm_and_stays_in_the_box(task_id, corner, moves):
    from vt_robosuite.envs.controller import ACTION_STEP

    e = vt_robosuite.make(task_id, occlusion="none")
    try:
        task = e.unwrapped.sim_env
        e.reset(seed=0)
        _drive(e, corner, 6)  # into a corner of the box: the clipped target holds it there
        assert _inside(task)
        for action, full in moves:
            moved = _drive(e, action, full + 3)
            # after the first step (from rest), each full step moves the hand 5.5-6.5 cm (the original's 6 cm)
            assert all(0.055 <= m <= 0.065 for m in moved[1:full]), (action, moved)
            assert max(moved[full + 1 :]) < 0.01  # then the box stops it (what is left is settling)
            assert _inside(task)
        assert ACTION_STEP == 0.06
    finally:
        e.close()


def test_box_clips_the_commanded_target():
    from vt_robosuite.envs.controller import ACTION_STEP

    e = vt_robosuite.make("PegInsertion-v0", occlusion="none")
    try:
        task = e.unwrapped.sim_env
        e.reset(seed=1)
        low, high = task.workspace
        for a in ([1, 1, 1], [-1, -1, -1], [0.5, -0.2, 0.1]):
            a = np.array(a, dtype=float)
            target = task.eef_pos + ACTION_STEP * task._arm_command(a)
            np.testing.assert_allclose(target, np.clip(task.eef_pos + ACTION_STEP * a, low, high), atol=1e-12)
        # under a random policy the hand stays at the box: fast diagonal moves that reverse can overshoot a clipped
        # target by up to ~2.5 cm (the arm's torque limits couple the axes), never more than 3 cm
        rng = np.random.default_rng(0)
        for _ in range(30):
            e.step(rng.uniform(-1, 1, 3).astype(np.float32))
            assert _inside(task, tol=0.03)
    finally:
        e.close()


def test_fast_controller_matches_robosuite():
    """The inner physics steps (all but the first of each control step) use a compiled copy of robosuite's OSC:
    same torques as robosuite's controller."""
    from vt_robosuite.envs.controller import FastOSC

    e = vt_robosuite.make("DoorOpen-v0", occlusion="none")
    try:
        task = e.unwrapped.sim_env
        e.reset(seed=0)
        robot = task.robots[0]
        fast = FastOSC(task)
        rng = np.random.default_rng(0)
        for _ in range(20):
            e.step(rng.uniform(-1, 1, 3).astype(np.float32))
            task.sim.step1()
            robot.control(np.append(rng.uniform(-1, 1, 3), 1.0), policy_step=True)  # robosuite's own path
            reference = np.array(task.sim.data.ctrl[fast.act])
            fast.prepare()
            np.testing.assert_allclose(fast.torques(), reference, rtol=1e-9, atol=1e-9)
            task.sim.step2()
    finally:
        e.close()
