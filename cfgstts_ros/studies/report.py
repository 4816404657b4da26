"""placeholder"""
def add_arguments(ap):
    pass
def main(args, p):
    raise NotImplementedError
