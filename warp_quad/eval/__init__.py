"""Evaluation: episode metrics (Table 1), the evaluation record (JSON schema), policy loading and rollouts."""
