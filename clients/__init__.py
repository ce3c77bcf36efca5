"""Operator-side clients of the Tandem server.

Everything under ``clients`` speaks the wire protocol (``protocol``) and nothing else of Tandem:
it never imports ``sim``, ``server``, ``storage`` or ``policies``, so a client runs on a machine
that has none of them installed (a VR headset's companion PC, a laptop with a controller).

- ``clients.session``: the Python client library (WebSocket session + REST helper).
- ``clients.sim_operator``: simulated human operators that stand in for a person in tests,
  benchmarks and demos.
"""
