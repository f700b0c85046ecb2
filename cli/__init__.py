"""The ``calwatch`` command line: thin click commands over ``monitor`` and ``registry``."""
