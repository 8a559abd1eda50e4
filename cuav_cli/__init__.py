"""The ``cuav`` command: the application layer above ``policies``, ``cuav_env`` and ``perception``."""
