"""Acting on fixed schedules: the schedules (``splits``), a schedule's env and rollout loop
(``rollout``), the built-in policies (``policies``), evaluation (``evaluate``), sim-B
collection (``collect``), tau's calibration (``calibrate``), a force model against the
simulator (``diagnose``), a head's reach (``reach``) and cloth rendering (``render``)."""
