# expect: expected a mapping of mission keys, got a list of 2
- name: bad  # <-
- duration: 30
