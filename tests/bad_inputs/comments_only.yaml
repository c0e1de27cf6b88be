# a map YAML with nothing in it
