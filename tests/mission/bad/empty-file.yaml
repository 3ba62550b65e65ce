# expect: the file is empty: expected a mapping of mission keys
