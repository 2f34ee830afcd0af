"""The built-in generators, declared exactly as plugins declare theirs: id = "module:Class".

This table is the built-in counterpart of a plugin's ``[project.entry-points.
"zmpbench.generators"]`` table, with the same syntax, read by the same code
(:func:`zmpbench.registry.register`); importing this package imports none of the modules
it names. A new built-in is one module here, one line below and its test.
"""

#: id -> entry point "module:Class" of every built-in generator
BUILT_IN: dict[str, str] = {
    "exact": "zmpbench.generators.exact:Exact",
    "kajita-preview": "zmpbench.generators.kajita:KajitaPreview",
    "hong-pzcsa": "zmpbench.generators.pzcsa:HongPzcsa",
    "pzcsa-dc": "zmpbench.generators.pzcsa_dc:PzcsaDc",
    "pzcsa-lpf": "zmpbench.generators.pzcsa_lpf:PzcsaLpf",
    "mpc": "zmpbench.generators.mpc:LinearMpc",
    "mpc-stepping": "zmpbench.generators.mpc_stepping:MpcStepping",
    "dcm-vrp": "zmpbench.generators.dcm_vrp:DcmVrp",
    "drake-zmp": "zmpbench.generators.drake_zmp:DrakeZmp",
    "drake-zmp-receding": "zmpbench.generators.drake_zmp:DrakeZmpReceding",
    "placo-lipm": "zmpbench.generators.placo_lipm:PlacoLipm",
    "kajita-2stage": "zmpbench.generators.kajita_2stage:KajitaTwoStage",
}
