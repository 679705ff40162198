"""``nsrl_gym/MiniGridNS-v0``: a MiniGrid room whose obstacle layout is a hidden parameter.

An 8x8 MiniGrid room (6x6 floor inside the outer wall), the agent starting in
the top-left corner facing east, the green goal in the bottom-right corner,
and a wall across the room's middle column with one gap, whose position is set
by one of three fixed layouts (hidden parameter ``layout`` in {0, 1, 2}: gap
at the top, bottom or middle row; Fig. 3.4 of the thesis moves the obstacles
during training), so each layout blocks the shortest path of the others.  A
layout change takes effect at the next ``reset`` (MiniGrid builds its grid
there).  Every layout leaves the goal reachable (tested).

MiniGrid's own rules apply unchanged: reward ``1 - 0.9 * steps / max_steps``
on reaching the goal (terminated), truncation after ``max_steps`` (default
MiniGrid's ``4 * size**2`` = 256), the agent's egocentric 7x7 view encoded as
(object, colour, state) bytes.  Observations are that view only
(``ImgObsWrapper``: ``uint8`` 7x7x3); the action space is MiniGrid's first
three actions (turn left, turn right, forward), the only ones that do
anything in a room without objects.
"""

from gymnasium import spaces

# The obstacle: a wall across column x = 4 with one gap, whose row moves with
# the layout (top, bottom, middle), so each layout blocks the others' paths.
WALL_X = 4
GAP_Y = (1, 6, 3)
LAYOUTS = tuple(tuple((WALL_X, y) for y in range(1, 7) if y != gap) for gap in GAP_Y)


def _env_class():
    from minigrid.core.grid import Grid
    from minigrid.core.mission import MissionSpace
    from minigrid.core.world_object import Goal, Wall
    from minigrid.minigrid_env import MiniGridEnv

    class MiniGridNSEnv(MiniGridEnv):
        """The non-stationary MiniGrid room (see the module docs)."""

        nsrl_param_ranges = {"layout": (0, len(LAYOUTS) - 1)}

        def __init__(self, size=8, layout=0, max_steps=None, **kwargs):
            self.layout = int(layout)
            super().__init__(
                mission_space=MissionSpace(mission_func=lambda: "get to the green goal square"),
                grid_size=size,
                max_steps=4 * size * size if max_steps is None else max_steps,
                see_through_walls=False,
                **kwargs,
            )
            self.action_space = spaces.Discrete(3)

        def _gen_grid(self, width, height):
            self.grid = Grid(width, height)
            self.grid.wall_rect(0, 0, width, height)
            for x, y in LAYOUTS[self.layout]:
                if x < width - 1 and y < height - 1:
                    self.grid.set(x, y, Wall())
            self.put_obj(Goal(), width - 2, height - 2)
            self.agent_pos = (1, 1)
            self.agent_dir = 0
            self.mission = "get to the green goal square"

    return MiniGridNSEnv


def make_minigrid_ns(**kwargs):
    """Entry point of ``nsrl_gym/MiniGridNS-v0``: the room, image observations only."""
    try:
        from minigrid.wrappers import ImgObsWrapper
    except ModuleNotFoundError as e:
        raise ModuleNotFoundError("minigrid-ns needs the minigrid package", name="minigrid") from e
    return ImgObsWrapper(_env_class()(**kwargs))
