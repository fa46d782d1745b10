"""hippojax.viz: the browser viewer of runs (viser) and its static export.

Takes RunRecords (NumPy, from ``hippojax.log``); imports no jax.

    viewer = hippojax.viz.Viewer(records)        # 127.0.0.1, a free port
    print(viewer.url); viewer.set_time(100); viewer.close()
    hippojax.viz.serve("runs/demo.mcap")         # blocks until Ctrl-C
    hippojax.viz.export_static(records, "runs/site")   # .viser + client, no Python to watch
"""

from ._export import export_static as export_static
from ._geometry import eta_to_wxyz as eta_to_wxyz
from ._geometry import ned_to_world as ned_to_world
from ._viewer import Viewer as Viewer
from ._viewer import serve as serve

__all__ = ["Viewer", "serve", "export_static", "eta_to_wxyz", "ned_to_world"]
