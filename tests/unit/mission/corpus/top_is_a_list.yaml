# expect: 2:1: <document>: wrong type: got a list
- format_version: 1
- name: broken
