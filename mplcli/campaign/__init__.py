"""Per-state trajectory-optimization campaigns (the seed's headline result).

- :mod:`~mplcli.campaign.controls`: the 25 controls, their bounds and deck targets;
- :mod:`~mplcli.campaign.cost`: the Appendix D cost over a flown trajectory;
- :mod:`~mplcli.campaign.config`: weights, PSO settings and bounds from TOML;
- :mod:`~mplcli.campaign.problem`: one state's swarm flown as an engine batch;
- :mod:`~mplcli.campaign.runner`: every state, in parallel, resumable, into ``runs/NAME``;
- :mod:`~mplcli.campaign.summary`: Table 3 and the statistics ``mplcli report`` prints.
"""
