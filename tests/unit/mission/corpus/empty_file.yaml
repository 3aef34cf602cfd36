# expect: 1:1: <document>: the file is empty
