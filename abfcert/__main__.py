from abfcert.cli.main import main

main()
