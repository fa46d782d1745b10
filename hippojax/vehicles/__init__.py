"""Built-in vehicles and the TOML loader.

``feelhippo()``: the thesis's AUV. ``remus100``: Fossen's REMUS 100 exactly as his
PythonVehicleSimulator implements it, the public reference to compare with.
"""

from hippojax.vehicles import remus100 as remus100
from hippojax.vehicles._iauv import iauv as iauv
from hippojax.vehicles._loader import feelhippo as feelhippo
from hippojax.vehicles._loader import load_vehicle as load_vehicle
from hippojax.vehicles._loader import vehicle_config as vehicle_config
