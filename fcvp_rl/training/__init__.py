"""The trainers: the budgets' structured configs (``schemas``), the env factory and
validation scorer the trainers share (``common``), the vision policy's (``vision``), the
sim-B heads' (``heads``) and the force model's (``force_model``)."""
