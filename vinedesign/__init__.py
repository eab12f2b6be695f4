"""vinedesign: CAD, prediction, planning and controller tooling for two-tape vine robots.

The flow of the package follows the flow of the work:

    design (TOML file, validated)  ->  parts (meshes, via the one kernel module)
                                   ->  model (pure-math prediction and checks)
                                   ->  plan (fixed-angle growth paths)
                                   ->  controller (configuration, firmware, push)
"""

__version__ = "0.1.0"
