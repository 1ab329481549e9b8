"""A third DBW profile that lives only in the test suite (registered by test_profiles.py
through a test-only distribution's entry point): the bench frames at 40 Hz, no MAC."""
from dbw_can_bridge.profiles.eco_dbw import EcoDbwProfile


class TinyTestProfile(EcoDbwProfile):
    name = 'tiny_test'
    description = 'test-only profile: the bench frames at 40 Hz'
    command_period_s = 0.025
    supports_auth = False


class NotAProfile:
    pass
