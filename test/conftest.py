"""Shared pytest configuration."""


def pytest_configure(config):
    for marker in ('flake8', 'linter', 'pep257'):
        config.addinivalue_line('markers', f'{marker}: lint check')
