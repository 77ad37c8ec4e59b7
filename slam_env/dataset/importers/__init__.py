"""Importers of real recorded logs, each turning one log format into a
:class:`~slam_env.dataset.Dataset`: ``mrclam`` (UTIAS MRCLAM), ``gutmann`` (the Gutmann AIBO
log); what they share: ``common`` (step-length check, detection slots, the assembly of the
dataset), ``tables`` (the strict reader of numeric table files) and ``kinematics`` (unicycle
integration, pose interpolation)."""
