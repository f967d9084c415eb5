"""The bake job: settings and the scene's arrays → the core → a result, with its plan, prediction and
report; shared by the operators, the batch script and its shards."""
