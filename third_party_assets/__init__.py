"""Model assets of rat_suite, installed as `rat_suite.third_party_assets`."""
